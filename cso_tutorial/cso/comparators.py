"""What the two learned comparators of the CSO paper share: training runs, checkpoints, cards.

The CSO paper compares its policy with two learned global policies, rebuilt in
:mod:`~.neural_comapping` (NeuralCoMapping, Ye et al., CVPR 2022) and :mod:`~.ans` (Active Neural
SLAM's global policy, Chaplot et al., ICLR 2020). Both are trained here the same way as the CSO
policy's PPO runs (:mod:`~.train`), so that the comparison differs only in the policy:

- episode ``k`` explores the training scene :func:`~.train.scene_for_episode` (seed and index
  alone pick it; a curriculum of small and middle scenes first), from a random start, in the
  decision-level model (:class:`~cso_tutorial.exploration.decision_model.ModelRolloutEnv`: the
  pymunk env starts each episode, every later decision runs without physics), with the critic's
  map channels on and the env's ``"area"`` reward (``path_cost_per_m`` per metre driven is
  subtracted; ANS's reward has no path term, so it passes 0);
- ``episodes_per_update`` whole episodes feed one :func:`~.ppo.ppo_update`; the episodes may run
  in ``workers`` processes and give the same transitions for any number of them (each episode's
  scene, reset seed and sampling generator depend only on the run's seed and its index);
- the run ends with the final weights saved in ``out`` (:func:`~.checkpoint.save_checkpoint`'s
  format plus a ``"kind"`` field, so a checkpoint of one policy is never loaded as another's),
  ``train_log.csv`` (one row per update), ``episodes.csv`` (one row per episode) and a card,
  ``README.md``, with the exact command that made it. There is no validation and no resume: these
  are comparators, trained once with their papers' PPO settings.

Checkpoints are read back with ``torch.load(..., weights_only=True)`` (no pickled code runs) by
:func:`load_comparator`, which checks the kind, the weights' SHA-256 against ``config.json``, and
that the weights fit the stored architecture and are finite.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..exploration.config import DEFAULT_SENSOR, check_sensor
from ..exploration.env import ExplorationConfig, make_config
from ..exploration.factory import make_env, shared_env
from ..exploration.policies import GlobalPolicy
from ..files import atomic_open, atomic_write_text, check_output_dir
from ..parallel import map_in_order
from .checkpoint import AGENT_FILE, CONFIG_FILE, check_finite, read_config, torch_load
from .checkpoint import save_checkpoint as _save_checkpoint
from .episodes import scene_for_episode
from .ppo import PPOConfig, RolloutBuffer, make_optimizer, ppo_update, set_progress
from .rollout import EpisodeAdapter, episode_generator, reset_seed, run_episode
from .train_config import CRITIC_INPUTS

#: The two logs of a comparator run.
TRAIN_LOG, EPISODES_LOG, CARD = "train_log.csv", "episodes.csv", "README.md"
TRAIN_COLUMNS = [
    "update",
    "episodes",
    "samples",
    "mean_return",
    "mean_coverage",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clipfrac",
    "explained_variance",
    "epochs",
    "seconds",
]
EPISODE_COLUMNS = ["episode", "update", "scene", "category", "return", "steps", "local_steps"]
EPISODE_COLUMNS += ["coverage"]


def check_int(name: str, value, low: int) -> int:
    """``value`` if it is an integer ``>= low`` (not a bool), else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_seed(value) -> int | None:
    """A policy's ``seed``: None or an integer >= 0 (else a ValueError naming ``seed``)."""
    return None if value is None else check_int("seed", value, 0)


def check_bool(name: str, value) -> bool:
    """``value`` if it is True or False, else a ValueError naming ``name``."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


class CheckpointPolicy(GlobalPolicy):
    """A learned comparator's global policy, loaded from its checkpoint folder: the part that
    ANS's, NeuralCoMapping's and ARiADNE's policies share.

    A subclass sets :attr:`label` and :attr:`train_hint` (for the message of a missing
    checkpoint) and defines :meth:`default_folder`, :meth:`load` and ``reset``/``select``.

    Args:
        checkpoint: The checkpoint folder (default :meth:`default_folder`).
        deterministic: Act on the most probable choice (True) or sample.
        seed: Seeds the sampling when ``deterministic`` is False.

    Raises:
        FileNotFoundError: the folder has no ``config.json`` (the message names the command that
            trains one).
        ValueError: a bad argument, or a checkpoint of another kind (:meth:`load`).
    """

    #: The comparator's name in messages ("ANS").
    label = ""
    #: How to make the default checkpoint (named when it is missing).
    train_hint = ""

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        deterministic: bool = True,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        self.deterministic = check_bool("deterministic", deterministic)
        self.seed = check_seed(seed)
        if checkpoint is not None and not isinstance(checkpoint, str | Path):
            raise ValueError(f"checkpoint must be a folder path or None, got {checkpoint!r}")
        folder = Path(checkpoint) if checkpoint is not None else self.default_folder()
        if not (folder / "config.json").is_file():
            raise FileNotFoundError(
                f"no {self.label} checkpoint in {folder} (config.json missing); {self.train_hint}"
            )
        torch.set_num_threads(1)  # one decision is a small network: threads only add overhead
        self.agent, self.config = self.load(folder)
        self.checkpoint = folder
        self.reset()

    def default_folder(self) -> Path:
        """The shipped checkpoint folder of this comparator."""
        raise NotImplementedError

    def load(self, folder: Path) -> tuple[nn.Module, dict]:
        """``(agent, stored config)`` of the checkpoint in ``folder``."""
        raise NotImplementedError


def check_real(name: str, value, low: float, high: float, low_open: bool = False) -> float:
    real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    ok = real and math.isfinite(value) and (value > low if low_open else value >= low)
    if not (ok and value <= high):
        side = "(" if low_open else "["
        raise ValueError(f"{name} must be a number in {side}{low}, {high}], got {value!r}")
    return float(value)


@dataclass
class ComparatorTrainConfig:
    """Settings of a comparator's training run (every field checked; a bad one raises ValueError
    naming it)."""

    episodes: int
    """training episodes in total"""
    seed: int = 0
    """seeds the initial weights, scenes, resets, action sampling and minibatch shuffles"""
    workers: int = 1
    """processes running the episodes of an update (the result does not depend on it)"""
    episodes_per_update: int = 4
    """whole episodes per PPO update"""
    max_local_steps: int = 1000
    """local-step cap of a training episode (40 decisions of K = 25)"""
    curriculum_fraction: float = 0.3
    """first fraction of the episodes drawn from small and middle scenes only"""
    random_start: bool = True
    """random start pose in training episodes"""
    sensor: str = DEFAULT_SENSOR
    """the exploration regime (:data:`~cso_tutorial.exploration.env.REGIMES`; the comparison
    regime, that of the shipped CSO checkpoint, is ``"depth"``)"""
    path_cost_per_m: float = 0.01
    """reward subtracted per metre driven (the env's ``"area"`` reward; ANS: 0)"""
    reward_scale: float = 1.0
    """multiplies the env's reward before PPO sees it"""
    gamma_per_local_step: float | None = 0.998
    """semi-MDP discount per local step (a decision of k local steps: this ** k, as CSO's runs);
    None: the constant ``ppo.gamma`` per decision (as the papers)"""
    critic_input: str = "privileged"
    """the critic's map: ``"privileged"`` (its ``explorable`` channel is the ground truth, as
    NeuralCoMapping's critic and CSO's) or ``"observed"`` (that channel zeroed)"""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyperparameters"""

    def __post_init__(self) -> None:

        check_int("episodes", self.episodes, 1)
        check_int("seed", self.seed, 0)
        check_int("workers", self.workers, 1)
        check_int("episodes_per_update", self.episodes_per_update, 1)
        check_int("max_local_steps", self.max_local_steps, 1)
        check_real("curriculum_fraction", self.curriculum_fraction, 0.0, 1.0)
        check_bool("random_start", self.random_start)
        check_sensor(self.sensor)
        check_real("path_cost_per_m", self.path_cost_per_m, 0.0, math.inf)
        check_real("reward_scale", self.reward_scale, 0.0, math.inf, low_open=True)
        if self.gamma_per_local_step is not None:
            check_real("gamma_per_local_step", self.gamma_per_local_step, 0.0, 1.0, True)
        if self.critic_input not in CRITIC_INPUTS:
            raise ValueError(
                f"critic_input must be one of {', '.join(CRITIC_INPUTS)}, got {self.critic_input!r}"
            )
        if not isinstance(self.ppo, PPOConfig):
            raise ValueError(f"ppo must be a PPOConfig, got {type(self.ppo).__name__}")

    @property
    def num_updates(self) -> int:
        return -(-self.episodes // self.episodes_per_update)

    def to_dict(self) -> dict:
        return asdict(self)


# ----------------------------------------------------------------------------------------------
# Episodes


def env_config(config: ComparatorTrainConfig) -> ExplorationConfig:
    """The training env's config: the critic's map channels, the ``"area"`` reward and
    ``config.path_cost_per_m``."""
    return make_config(
        max_steps=config.max_local_steps,
        random_start=config.random_start,
        map_channels=True,
        sensor=config.sensor,
        reward="area",
        path_cost_per_m=config.path_cost_per_m,
    )


def make_rollout_env(config: ComparatorTrainConfig):
    """A new training env of ``config``: the decision-level model of :func:`env_config`."""
    return make_env(env_config(config), model=True)


def rollout_env(config: ComparatorTrainConfig):
    """This process's training env for ``config`` (built once, reused by later episodes)."""
    return shared_env(env_config(config), model=True)


def episode_setup(config: ComparatorTrainConfig, episode: int):
    """``(scene, plan, reset seed, sampling generator)`` of training episode ``episode``: the
    same streams as the CSO runs of :mod:`~.train`."""
    scene = scene_for_episode(config, episode)
    return (
        scene,
        scene.floorplan(),
        reset_seed(config.seed, episode),
        episode_generator(config.seed, episode),
    )


#: ``adapter_fn(config, agent) -> EpisodeAdapter``: what a comparator's agent sees in a training
#: episode and what its action means (:class:`~.rollout.EpisodeAdapter`).
AdapterFn = Callable[[ComparatorTrainConfig, nn.Module], EpisodeAdapter]


def training_episode(
    adapter_fn: AdapterFn, config: ComparatorTrainConfig, agent: nn.Module, env, episode: int
) -> tuple[RolloutBuffer, dict]:
    """Training episode ``episode`` (:func:`episode_setup`) in its own buffer: the semi-MDP
    episode of :func:`~.rollout.run_episode` with the comparator's adapter; ``(buffer, row)``."""
    scene, plan, seed, gen = episode_setup(config, episode)
    buffer = RolloutBuffer()
    row = run_episode(
        env,
        agent,
        adapter_fn(config, agent),
        plan,
        seed,
        buffer,
        gen,
        config.ppo.gamma,
        config.reward_scale,
        config.gamma_per_local_step,
    )
    row.update(episode=episode, scene=scene.name, category=scene.category)
    return buffer, row


def _episode_job(job: tuple) -> tuple[RolloutBuffer, dict]:
    """One training episode in a worker process: the agent rebuilt from its state."""
    adapter_fn, agent_cls, agent_config, state, config, episode = job
    torch.set_num_threads(1)
    agent = agent_cls(agent_config)
    agent.load_state_dict(state)
    return training_episode(adapter_fn, config, agent, rollout_env(config), episode)


def collect_episodes(
    adapter_fn: AdapterFn,
    agent: nn.Module,
    config: ComparatorTrainConfig,
    episodes: range,
) -> tuple[RolloutBuffer, list[dict]]:
    """The transitions of ``episodes`` in one buffer and their rows (``workers`` processes)."""
    if config.workers > 1 and len(episodes) > 1:
        state = {k: v.detach().clone() for k, v in agent.state_dict().items()}
        jobs = [(adapter_fn, type(agent), agent.config, state, config, e) for e in episodes]
        results = map_in_order(_episode_job, jobs, config.workers)
    else:
        env = rollout_env(config)
        results = [training_episode(adapter_fn, config, agent, env, e) for e in episodes]
    buffer = RolloutBuffer()
    rows = []
    for part, row in results:
        for name in ("obs", "actions", "logprobs", "rewards", "dones", "values", "discounts"):
            getattr(buffer, name).extend(getattr(part, name))
        rows.append(row)
    return buffer, rows


# ----------------------------------------------------------------------------------------------
# Checkpoints


def save_comparator(folder: str | Path, agent: nn.Module, kind: str, extra: dict | None = None):
    """:func:`~.checkpoint.save_checkpoint` of ``agent`` with ``"kind": kind`` in its
    ``config.json``."""
    return _save_checkpoint(folder, agent, {**(extra or {}), "kind": kind})


def load_comparator(folder: str | Path, kind: str, agent_cls, config_cls) -> tuple[nn.Module, dict]:
    """The agent of a comparator checkpoint folder, in eval mode, and its ``config.json``.

    Args:
        folder: checkpoint folder (``config.json`` + ``agent.pt``).
        kind: the ``"kind"`` the folder's ``config.json`` must hold.
        agent_cls: builds the agent from a config (``agent_cls(config)``).
        config_cls: its config class, with ``from_dict``.

    Raises:
        FileNotFoundError: ``config.json`` or ``agent.pt`` is missing.
        ValueError: the checkpoint is of another kind, a file is corrupt, ``agent.pt`` is not the
            file ``config.json`` was saved with, or the weights do not fit the architecture or
            hold NaN/inf.
    """
    folder = Path(folder)
    config = read_config(folder)
    if config.get("kind") != kind:
        raise ValueError(
            f"{folder / CONFIG_FILE}: field 'kind' must be {kind!r}, got {config.get('kind')!r} "
            "(a checkpoint of another policy)"
        )
    path = folder / AGENT_FILE
    state, digest = torch_load(path)
    if config.get("agent_sha256") not in (None, digest):
        raise ValueError(
            f"{path} is not the file {folder / CONFIG_FILE} was saved with (its SHA-256 differs "
            "from field 'agent_sha256')"
        )
    try:
        agent = agent_cls(config_cls.from_dict(config.get("agent")))
    except (ValueError, TypeError, AttributeError, KeyError) as err:
        raise ValueError(
            f"{folder / CONFIG_FILE}: field 'agent' is not an agent config: {err}"
        ) from err
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{path}: expected a state dict of tensors, got {type(state).__name__}")
    check_finite(state, path)
    try:
        agent.load_state_dict(state)
    except RuntimeError as err:
        detail = " ".join(line.strip() for line in str(err).splitlines()[:3])
        raise ValueError(f"{path}: weights do not match the architecture: {detail}") from err
    agent.eval()
    return agent, config


# ----------------------------------------------------------------------------------------------
# The training run


def python_command(module: str, function: str, kwargs: dict, imports: dict[str, str]) -> str:
    """The ``python -c`` line that calls ``module.function(**kwargs)`` (reprs of the values;
    ``imports`` maps the class names those reprs use to their modules)."""
    lines = [f"from {mod} import {name}" for name, mod in sorted(imports.items())]
    lines.append(f"from {module} import {function}")
    args = ", ".join(f"{k}={v!r}" for k, v in kwargs.items())
    return f'python -c "{"; ".join(lines)}; {function}({args})"'


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    buffer = io.StringIO()
    w = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    with atomic_open(path, "w", newline="") as f:
        f.write(buffer.getvalue())


@dataclass
class Card:
    """What a run's ``README.md`` says besides its settings and results."""

    title: str
    """first line, e.g. ``"NeuralCoMapping (single robot)"``"""
    paper: str
    """the paper the policy rebuilds"""
    summary: str
    """what the policy is and how it differs from the paper (markdown)"""
    load: str
    """how to use the checkpoint (markdown)"""


def write_card(
    out: Path,
    card: Card,
    command: str,
    config: ComparatorTrainConfig,
    agent_config,
    final: dict,
    seconds: float,
) -> Path:
    """The run's ``README.md``: what it is, the exact command, settings, last update's numbers."""
    settings = "\n".join(f"| `{k}` | `{v}` |" for k, v in config.to_dict().items() if k != "ppo")
    ppo = "\n".join(f"| `ppo.{k}` | `{v}` |" for k, v in asdict(config.ppo).items())
    last = "\n".join(
        f"| `{k}` | {v:.4g} |" if isinstance(v, float) else f"| `{k}` | {v} |"
        for k, v in final.items()
    )
    text = f"""# {out.name}: {card.title}

Rebuilds the global policy of {card.paper}.

{card.summary}

{card.load}

Made by ({seconds:.0f} s):

```
{command}
```

| file | what |
| --- | --- |
| `config.json`, `agent.pt` | the final weights (`kind`, architecture, settings, command) |
| `train_log.csv` | one row per PPO update: returns, coverage, losses, KL, clip fraction |
| `episodes.csv` | one row per training episode: scene, return, decisions, local steps, coverage |

Architecture: `{agent_config!r}`

| setting | value |
| --- | --- |
{settings}
{ppo}

Last update:

| | |
| --- | --- |
{last}
"""
    return atomic_write_text(out / CARD, text)


def train_comparator(
    *,
    kind: str,
    agent_cls,
    agent_config,
    config: ComparatorTrainConfig,
    out: str | Path,
    adapter_fn: AdapterFn,
    card: Card,
    command: str,
    progress: bool = False,
) -> Path:
    """Train a comparator from seeded random weights into ``out`` (see the module docstring).

    Raises:
        ValueError: ``out`` is unusable or already holds a run (before any training).
    """
    from tqdm.auto import tqdm

    if out is None or not isinstance(out, str | Path):
        raise ValueError(f"out must be a folder path, got {out!r}")
    out = check_output_dir(out, "out")
    held = [name for name in (CONFIG_FILE, TRAIN_LOG, EPISODES_LOG) if (out / name).exists()]
    if held:
        raise ValueError(f"out: {out} already holds a run ({', '.join(held)}); use another folder")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(config.seed)
        agent = agent_cls(agent_config)
        agent.train()
        optimizer = make_optimizer(agent, config.ppo)
        gen = torch.Generator().manual_seed(config.seed)
        n = config.num_updates
        log, episode_rows = [], []
        t0 = time.perf_counter()
        with tqdm(total=config.episodes, desc=kind, unit="ep", disable=not progress) as bar:
            for update in range(1, n + 1):
                clip = set_progress(optimizer, config.ppo, 1.0 - (update - 1) / n)
                first = (update - 1) * config.episodes_per_update
                episodes = range(first, min(first + config.episodes_per_update, config.episodes))
                buffer, rows = collect_episodes(adapter_fn, agent, config, episodes)
                stats = {}
                if len(buffer) > 1:
                    rollout = buffer.stacked()
                    obs = rollout["obs"]
                    if config.ppo.bucket_minibatches and "node_mask" in obs:
                        rollout["sizes"] = obs["node_mask"].sum(-1)
                    stats = ppo_update(
                        agent, optimizer, rollout, torch.zeros(1), config.ppo, clip, gen
                    )
                for row in rows:
                    row["update"] = update
                episode_rows += rows
                log.append(
                    {
                        "update": update,
                        "episodes": episodes.stop,
                        "samples": len(buffer),
                        "mean_return": float(np.mean([r["return"] for r in rows])),
                        "mean_coverage": float(np.mean([r["coverage"] for r in rows])),
                        **stats,
                        "seconds": time.perf_counter() - t0,
                    }
                )
                _write_csv(out / TRAIN_LOG, TRAIN_COLUMNS, log)
                _write_csv(out / EPISODES_LOG, EPISODE_COLUMNS, episode_rows)
                bar.update(len(episodes))
        seconds = time.perf_counter() - t0
        extra = {"train": config.to_dict(), "command": command, "updates": n, "seconds": seconds}
        save_comparator(out, agent, kind, extra)
        final = {k: v for k, v in log[-1].items() if k in TRAIN_COLUMNS}
        write_card(out, card, command, config, agent_config, final, seconds)
    finally:
        torch.set_num_threads(threads)
    return out


#: The settings a ``train_<name>`` call records in its command, in this order (each with its
#: value, given or default), before any other :class:`ComparatorTrainConfig` field it is given.
RECORDED_SETTINGS = (
    "episodes_per_update",
    "max_local_steps",
    "curriculum_fraction",
    "sensor",
    "gamma_per_local_step",
    "path_cost_per_m",
    "reward_scale",
)


@dataclass(frozen=True)
class ComparatorTraining:
    """What one learned comparator's ``train_<name>`` needs besides the shared settings: its
    network, adapter, card and defaults (each module declares one, :meth:`train` does the rest).

    Attributes:
        module: The module of the ``train_<name>`` function (recorded in the command).
        function: Its name.
        imports: The class names the recorded command's reprs use, and their modules.
        kind: The checkpoint's ``"kind"``.
        agent_cls: The network, built from an ``agent_config_cls``.
        agent_config_cls: The network's config class.
        default_agent: The network's default config.
        default_ppo: The PPO settings of the comparator's paper.
        adapter_fn: The episode adapter of a network.
        card: What the run's ``README.md`` says.
        defaults: :class:`ComparatorTrainConfig` fields whose default differs for this one.
    """

    module: str
    function: str
    imports: dict[str, str]
    kind: str
    agent_cls: type
    agent_config_cls: type
    default_agent: Callable[[], object]
    default_ppo: Callable[[], PPOConfig]
    adapter_fn: AdapterFn
    card: Card
    defaults: dict = field(default_factory=dict)

    def train(
        self,
        episodes: int,
        seed: int,
        out: str | Path,
        workers: int = 1,
        *,
        agent=None,
        ppo: PPOConfig | None = None,
        progress: bool = False,
        command: str | None = None,
        **settings,
    ) -> Path:
        """Train the comparator with PPO in the decision-level model into ``out``.

        Args:
            episodes: training episodes.
            seed: seeds the weights, scenes, resets, sampling and minibatches.
            out: output folder (must not hold a run).
            workers: processes running the episodes of an update (the same result for any
                number).
            agent: the network's config (default ``default_agent()``).
            ppo: PPO settings (default ``default_ppo()``, the comparator's paper's).
            progress: show a progress bar.
            command: the command line to record (default: the ``python -c`` line of this call).
            **settings: further :class:`ComparatorTrainConfig` fields (``episodes_per_update``,
                ``max_local_steps``, ``sensor``, ...; their defaults are the config's, with
                :attr:`defaults` over them).

        Returns:
            ``out``, holding ``config.json`` + ``agent.pt``, ``train_log.csv``,
            ``episodes.csv`` and ``README.md``.

        Raises:
            ValueError: a bad argument (naming it), or ``out`` already holds a run.
        """
        agent = self.default_agent() if agent is None else agent
        if not isinstance(agent, self.agent_config_cls):
            name = self.agent_config_cls.__name__
            raise ValueError(f"agent must be an {name} or None, got {type(agent).__name__}")
        ppo = self.default_ppo() if ppo is None else ppo
        defaults = ComparatorTrainConfig(episodes=1)
        recorded = {k: self.defaults.get(k, getattr(defaults, k)) for k in RECORDED_SETTINGS}
        settings = recorded | settings
        config = ComparatorTrainConfig(episodes, seed, workers, **settings, ppo=ppo)
        check_bool("progress", progress)
        if command is None:
            kwargs = {"episodes": episodes, "seed": seed, "out": str(out), "workers": workers}
            kwargs.update(**settings, agent=agent, ppo=ppo)
            command = python_command(self.module, self.function, kwargs, self.imports)
        return train_comparator(
            kind=self.kind,
            agent_cls=self.agent_cls,
            agent_config=agent,
            config=config,
            out=out,
            adapter_fn=self.adapter_fn,
            card=self.card,
            command=command,
            progress=progress,
        )
