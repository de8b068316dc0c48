"""Training the CSO global policy with PPO on generated scenes (``train-cso``).

One PPO update consumes the transitions of ``episodes_per_update`` whole episodes, one global
step (one frontier decision) per transition:

0. Optionally (``bc_policy``) the actor is first fitted to a heuristic teacher's choices on
   ``bc_episodes`` training episodes (:mod:`~.imitation`); the default run starts from random
   weights.
1. Episode ``k`` explores the training scene ``scene_for_episode(config, k)``: drawn from the train
   split (:mod:`~.scenes`) by a generator seeded with ``(seed, k)``; during the first
   ``curriculum_fraction`` of the run only small and middle scenes (short episodes, quick signal),
   afterwards all four categories in the split's proportions. The start pose is random
   (``random_start``) and the episode is capped at ``max_local_steps`` local steps (truncation is
   bootstrapped with the critic's value of the final state).
2. The agent samples frontiers from ``Pi_mask(f | s)``; the env returns the explored-area reward.
   A global step lasts ``k`` local steps, ``k`` between 1 and K = 25 (it ends early when the goal
   is reached or its frontier explored), so with ``gamma_per_local_step`` the transition is
   discounted by ``gamma_per_local_step ** k`` (a semi-MDP): area found sooner *in time* is worth
   more, which is what coverage curves measure. A constant per-decision discount would instead
   favour decisions that find much area each, however long they take.
3. :func:`~.ppo.ppo_update` runs GAE and the clipped-surrogate epochs. With ``workers > 1``
   only the actor's side runs at once: the next episodes need nothing else, so the critic's
   epochs (:class:`~.ppo.CriticUpdate`) run in one of the rollout workers beside them, and the
   episodes are valued by the updated critic when both are done. The weights are those of
   running the whole update first (to rounding; bit for bit at one update thread), and a
   checkpoint or a validation always sees a whole update.
4. Every ``val_every`` updates (and once before training) the deterministic policy explores the
   first validation scenes; the weights with the best mean coverage over the validation budget
   (area under the coverage curve, :func:`evaluate_policy`) so far are saved as the output
   folder's ``agent.pt`` (the untrained weights stay there if no update beats them).

Output folder: ``config.json`` + ``agent.pt`` (best on validation), ``train_log.csv`` (one row per
update), ``episodes.csv`` (one row per episode) and ``latest/``, the checkpoint ``--resume``
continues from, bit for bit (the scene and reset seed of each episode depend only on its index):
the newest weights with the optimiser and generator state, written before the first episode
(update 0, after the warm start and the initial validation), after the first update, every
``checkpoint_every`` updates and after the last.

Interruptions (Ctrl-C, a crash) lose at most the updates since the last checkpoint:

- every file is written atomically, and ``latest/train_state.pt`` alone restores the run, so a
  checkpoint is the old one or the new one, never a mix (:mod:`~.checkpoint`);
- the logs are appended to; on resume their rows after the checkpoint, and a last line cut short,
  are dropped;
- a run stopped before its first checkpoint left no logs: ``--resume`` starts it from the
  beginning (with a warning), and so does a new run in that folder.

``--resume`` continues the stored run with its stored settings: settings that differ raise a
ValueError naming each field with both values, except that ``episodes`` may grow (the run is
extended, with a warning, see :func:`resume_config`) and ``checkpoint_every`` may change.
"""

from __future__ import annotations

import csv
import io
import math
import sys
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..exploration.env import ExplorationConfig, make_config
from ..exploration.factory import make_env, shared_env
from ..exploration.scenes import Scene, scenes
from ..files import atomic_open, check_output_dir
from ..world import SIZE_CATEGORIES
from .agents import CsoAgent, CsoAgentConfig
from .checkpoint import TRAIN_STATE_FILE, load_train_state, read_config, save_checkpoint
from .critic import CriticConfig
from .ppo import (
    CriticUpdate,
    PPOConfig,
    RolloutBuffer,
    make_optimizer,
    ppo_update,
    set_progress,
)
from .rollout import episode_generator, reset_seed, run_episode, tensor_obs, value_episode

#: Size categories of the curriculum's first phase.
EARLY_CATEGORIES = ("small", "middle")


def default_ppo() -> PPOConfig:
    """PPO settings for CSO: NeuralCoMapping's clip 0.2, gamma 0.99 and GAE 0.95; a larger
    learning rate (1e-3, annealed), 10 epochs (stopped early at approx_kl 0.03) and the critic at
    the actor's rate, because a CPU run has about a hundred updates, not NeuralCoMapping's
    thousands (at lr 3e-4 and 4 epochs approx_kl stayed near 1e-4: the policy barely moved).
    Minibatches group graphs of similar size (``bucket_minibatches``: less padding, a quarter
    less update time)."""
    return PPOConfig(
        learning_rate=1e-3,
        critic_lr_scale=1.0,
        anneal_lr=True,
        gamma=0.99,
        gae_lambda=0.95,
        num_minibatches=4,
        update_epochs=10,
        clip_coef=0.2,
        anneal_clip=False,
        ent_coef=0.005,
        vf_coef=0.5,
        max_grad_norm=0.5,
        clip_grad_per_network=True,
        num_envs=1,
        target_kl=0.03,
        bucket_minibatches=True,
    )


def default_agent() -> CsoAgentConfig:
    """The trained agent: the CSO paper's GNN actor; NeuralCoMapping's critic layout at CPU size:
    channel widths 8, 16, 16, 16, 4 (against 64, 128, 128, 64, 16) and linear layers 128, 64
    (against 512, 256), 0.15 M parameters against 10 M, a forward and backward pass 2.3x cheaper
    than at a quarter width (``benchmarks/bench_train_throughput.py``). Checkpoints store their
    own sizes, so older ones (a quarter width, 512 and 256) still load."""
    return CsoAgentConfig(critic=CriticConfig(widths=(8, 16, 16, 16, 4), hidden=(128, 64)))


#: What PPO's validation may score (``TrainConfig.val_metric``).
VAL_METRICS = ("auc", "steps_to_95")
#: What the critic's map may show (``TrainConfig.critic_input``).
CRITIC_INPUTS = ("privileged", "observed")
#: Index of the ground-truth ``explorable`` channel in the critic's map.
EXPLORABLE_CHANNEL = 5
#: Where training episodes may run (``TrainConfig.rollouts``).
ROLLOUTS = ("env", "model")
#: The integer settings of :class:`TrainConfig` and their least values.
COUNTS = {
    "seed": 0,
    "episodes": 0,
    "episodes_per_update": 1,
    "max_local_steps": 1,
    "bc_episodes": 1,
    "bc_epochs": 1,
    "search_generations": 0,
    "search_population": 1,
    "search_episodes": 1,
    "dagger_rounds": 0,
    "dagger_episodes": 1,
    "dagger_epochs": 1,
    "workers": 1,
    "update_threads": 1,
    "checkpoint_every": 1,
    "val_every": 0,
    "val_scenes": 1,
    "dagger_val_scenes": 1,
    "val_max_local_steps": 1,
}


@dataclass
class TrainConfig:
    """Settings of a ``train-cso`` run."""

    episodes: int = 400
    """training episodes in total"""
    seed: int = 0
    """seeds scenes, resets, action sampling and minibatch shuffles"""
    episodes_per_update: int = 4
    """whole episodes collected per PPO update"""
    max_local_steps: int = 1000
    """local-step cap of a training episode (the env's max_steps; 40 global steps of K=25)"""
    curriculum_fraction: float = 0.3
    """first fraction of the episodes drawn from small and middle scenes only"""
    random_start: bool = True
    """random start pose in training episodes (validation uses each plan's start)"""
    reward_scale: float = 1.0
    """multiplies the env's reward before PPO sees it"""
    gamma_per_local_step: float | None = 0.998
    """semi-MDP discount per local step (a decision of k local steps: this ** k); None: the
    constant ppo.gamma per decision"""
    bc_policy: str | None = None
    """teacher policy name for a behaviour-cloning warm start of the actor (None: no warm start)"""
    bc_episodes: int = 40
    """teacher episodes on training scenes for the warm start"""
    bc_epochs: int = 20
    """epochs of behaviour cloning over those decisions"""
    search_generations: int = 0
    """generations of the cross-entropy search of the ``greedy-mix`` weights before DAgger and
    PPO (:mod:`~.search`; 0: none)"""
    search_population: int = 8
    """weight pairs scored per generation"""
    search_episodes: int = 8
    """training episodes (decision model) each pair is scored on, per generation"""
    search_std: float = 1.0
    """starting spread of the search around the prior's weights"""
    dagger_rounds: int = 0
    """rounds of DAgger before PPO (:mod:`~.dagger`; 0: none): the learner drives, the expert
    labels, the actor is fitted to every label so far"""
    dagger_expert: str = "oracle"
    """the registered policy that labels the DAgger states (default the privileged oracle)"""
    dagger_episodes: int = 16
    """training episodes labelled per DAgger round"""
    dagger_beta: float = 0.0
    """per-decision probability that the expert's choice is driven instead of the learner's"""
    dagger_epochs: int = 10
    """behaviour-cloning epochs over the aggregated labels after each round"""
    dagger_val_scenes: int = 12
    """validation scenes of the DAgger stage (the first of each category in turn)"""
    workers: int = 1
    """worker processes of the DAgger stage (labels and validation) and of the PPO episodes
    (each seeded by its index alone: the result does not depend on it)"""
    update_threads: int = 1
    """torch threads of the PPO update (the rollout workers are idle meanwhile, so 2 uses both
    cores; a float sum in another order may differ in its last bits from a 1-thread run)"""
    augment: bool = False
    """train each PPO episode on its scene under one of the square's 8 symmetries (rotation and
    flip augmentation, :meth:`~cso_tutorial.world.FloorPlan.transformed`), drawn from the seed and
    the episode index"""
    critic_input: str = "privileged"
    """what the critic's map shows: ``"privileged"`` (its ``explorable`` channel is the ground
    truth's reachable free space, as NeuralCoMapping's critic reads the explorable map; the
    critic only trains, so it may) or ``"observed"`` (that channel zeroed: only what the robot
    has seen)"""
    checkpoint_every: int = 5
    """updates between ``latest/`` checkpoints"""
    val_every: int = 10
    """updates between validation runs (0: never)"""
    val_scenes: int = 4
    """validation scenes used (the first of each category in turn: small, middle, large...)"""
    val_max_local_steps: int = 600
    """local-step budget of a validation episode (``val_metric = "auc"``)"""
    val_metric: str = "auc"
    """what PPO's validation keeps the best weights by: ``"auc"`` (mean coverage over
    ``val_max_local_steps``, :func:`evaluate_policy`) or ``"steps_to_95"`` (mean steps to 95 %
    with the env's own budget, :func:`~.dagger.validate_steps`: the metric of the comparison,
    slower)"""
    rollouts: str = "env"
    """where training episodes run: ``"env"`` (the pymunk env) or ``"model"`` (a decision-level
    model of it, :class:`~cso_tutorial.exploration.decision_model.ModelRolloutEnv`: no physics;
    validation always runs in the pymunk env)"""
    reward: str = "area"
    """the env's reward in training episodes, one of :data:`~cso_tutorial.exploration.env.REWARDS`
    (``"area"``: explored area minus path; ``"time"``: -1 per K local steps until the end)"""
    sensor: str = "lidar"
    """the exploration regime of training and validation episodes, a key of
    :data:`~cso_tutorial.exploration.env.REGIMES` (a stored config without it was trained with
    the lidar)"""
    ppo: PPOConfig = field(default_factory=default_ppo)
    """PPO hyperparameters"""
    agent: CsoAgentConfig = field(default_factory=default_agent)
    """network sizes"""

    def __post_init__(self) -> None:
        from ..exploration.env import REGIMES, REWARDS

        for name, allowed in (
            ("val_metric", VAL_METRICS),
            ("rollouts", ROLLOUTS),
            ("reward", REWARDS),
            ("sensor", tuple(REGIMES)),
            ("critic_input", CRITIC_INPUTS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"TrainConfig.{name} must be one of {', '.join(allowed)}, "
                    f"got {getattr(self, name)!r}"
                )
        for name, low in COUNTS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"TrainConfig.{name} must be an integer >= {low}, got {value!r}")
        if self.episodes < 1 and not (self.dagger_rounds or self.search_generations):
            raise ValueError(
                f"TrainConfig.episodes must be an integer >= 1 (0 only with a DAgger or search "
                f"stage), got {self.episodes}"
            )
        for name in ("val_scenes", "dagger_val_scenes"):
            if not 1 <= getattr(self, name) <= 29:
                raise ValueError(
                    f"TrainConfig.{name} must be between 1 and 29 (the validation split), "
                    f"got {getattr(self, name)}"
                )
        self._check_reals()
        from ..exploration.policies import check_policy_name

        check_policy_name(self.dagger_expert)
        if self.search_generations and self.agent.actor.prior != "greedy-mix":
            raise ValueError(
                "TrainConfig.search_generations needs the greedy-mix prior (agent.actor.prior), "
                f"got prior {self.agent.actor.prior!r}"
            )
        if self.search_population < 4:
            raise ValueError(
                f"TrainConfig.search_population must be >= 4, got {self.search_population}"
            )
        if not 0.0 <= self.dagger_beta <= 1.0:
            raise ValueError(f"TrainConfig.dagger_beta must be in [0, 1], got {self.dagger_beta!r}")

    def _check_reals(self) -> None:
        """The real-valued settings, PPO's included (each in its range, finite)."""
        ppo = self.ppo
        for name, value, low, high, open_low in (
            ("curriculum_fraction", self.curriculum_fraction, 0.0, 1.0, False),
            ("reward_scale", self.reward_scale, 0.0, math.inf, True),
            ("search_std", self.search_std, 0.0, math.inf, True),
            ("ppo.learning_rate", ppo.learning_rate, 0.0, math.inf, True),
            ("ppo.prior_lr_scale", ppo.prior_lr_scale, 0.0, math.inf, True),
            ("ppo.kl_ref_coef", ppo.kl_ref_coef, 0.0, math.inf, False),
        ):
            inside = value > low if open_low else value >= low
            if not (math.isfinite(value) and inside and value <= high):
                bracket = "(" if open_low else "["
                raise ValueError(
                    f"TrainConfig.{name} must be a finite number in {bracket}{low:g}, {high:g}], "
                    f"got {value!r}"
                )
        if ppo.update_epochs < 1:
            raise ValueError(f"TrainConfig.ppo.update_epochs must be >= 1, got {ppo.update_epochs}")
        gamma = self.gamma_per_local_step
        if gamma is not None and not 0.0 < gamma <= 1.0:
            raise ValueError(f"TrainConfig.gamma_per_local_step must be in (0, 1], got {gamma!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["agent"] = self.agent.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict, where: str = "train config") -> TrainConfig:
        """Inverse of :meth:`to_dict`; a dict that is not one raises ValueError naming ``where``."""
        try:
            d = dict(d)
            d["ppo"] = PPOConfig(**d["ppo"])
            d["agent"] = CsoAgentConfig.from_dict(d["agent"])
            return cls(**d)
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{where}: not a train-cso config ({err})") from err

    @property
    def num_updates(self) -> int:
        return -(-self.episodes // self.episodes_per_update)


def scene_for_episode(config: TrainConfig, episode: int) -> Scene:
    """The training scene of episode ``episode`` (depends only on the seed and the index)."""
    rng = np.random.default_rng([config.seed, episode])
    early = episode < config.curriculum_fraction * config.episodes
    pool = scenes("train", EARLY_CATEGORIES if early else None)
    return pool[int(rng.integers(len(pool)))]


def bc_scene(config: TrainConfig, k: int) -> Scene:
    """The training scene of the ``k``-th teacher episode (a stream apart from the PPO episodes)."""
    rng = np.random.default_rng([config.seed, 1_000_000 + k])
    pool = scenes("train")
    return pool[int(rng.integers(len(pool)))]


def validation_scenes(n: int) -> list[Scene]:
    """The first ``n`` validation scenes, cycling through the categories (small, middle, ...)."""
    by_cat: dict[str, list[Scene]] = {}
    for s in scenes("val"):
        by_cat.setdefault(s.category, []).append(s)
    order = ["small", "middle", "large", "middle", "super-large", "large", "middle"]
    picked, used = [], {c: 0 for c in by_cat}
    while len(picked) < n:
        for c in order:
            if len(picked) < n and used[c] < len(by_cat[c]):
                picked.append(by_cat[c][used[c]])
                used[c] += 1
    return picked


def env_config(
    max_local_steps: int,
    random_start: bool,
    map_channels: bool = True,
    sensor: str = "lidar",
    reward: str = "area",
) -> ExplorationConfig:
    """The :class:`~cso_tutorial.exploration.env.ExplorationConfig` of CSO's training and
    validation envs (for :func:`~cso_tutorial.exploration.factory.make_env`)."""
    return make_config(
        max_steps=max_local_steps,
        random_start=random_start,
        map_channels=map_channels,
        sensor=sensor,
        reward=reward,
    )


class CsoEpisodeAdapter:
    """CSO's view of a training episode (:mod:`.rollout`): the env's graph observation and
    map, the action a frontier row. With ``privileged=False`` the stored maps have their
    ground-truth ``explorable`` channel zeroed (``TrainConfig.critic_input = "observed"``; only
    the critic reads the map). NeuralCoMapping's episodes are the same."""

    value_keys = ("map",)

    def __init__(self, privileged: bool = True) -> None:
        self.privileged = privileged

    def reset(self, obs: dict, info: dict) -> None:
        pass

    def observe(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        tobs = self.final_obs(obs, info)
        # The map's cells are 0 or 1: stored as bytes, a quarter of the memory and of what a
        # worker sends back (the critic reads it as float).
        tobs["map"] = tobs["map"].to(torch.uint8)
        return tobs

    def env_action(self, action: torch.Tensor, info: dict) -> int:
        return int(action[0])

    def final_obs(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        tobs = tensor_obs(obs)
        if not self.privileged:
            tobs["map"][:, EXPLORABLE_CHANNEL] = 0.0
        return tobs


def run_training_episode(
    env,
    agent: CsoAgent,
    plan,
    reset_seed: int,
    buffer: RolloutBuffer,
    gen: torch.Generator,
    gamma: float,
    reward_scale: float,
    gamma_per_local_step: float | None = None,
    privileged: bool = True,
    value: bool = True,
) -> dict:
    """Explore one scene with the sampling policy, appending transitions to ``buffer``: the
    semi-MDP episode of :func:`.rollout.run_episode` with :class:`CsoEpisodeAdapter` (its
    arguments and the row it returns are documented there)."""
    adapter = CsoEpisodeAdapter(privileged)
    return run_episode(
        env,
        agent,
        adapter,
        plan,
        reset_seed,
        buffer,
        gen,
        gamma,
        reward_scale,
        gamma_per_local_step,
        value=value,
    )


def evaluate_policy(
    agent: CsoAgent, scene_list: list[Scene], max_local_steps: int, sensor: str = "lidar"
) -> list[float]:
    """Mean coverage over the local-step budget (the area under the coverage curve divided by the
    budget; after the episode ends its final coverage counts) of the deterministic policy on each
    scene, from the plan's start. It rewards both completeness and speed."""
    env = make_env(
        env_config(max_local_steps, random_start=False, map_channels=False, sensor=sensor)
    )
    out = []
    for scene in scene_list:
        obs, info = env.reset(seed=0, options={"plan": scene.floorplan()})
        curve = [info["coverage"]]
        while np.asarray(obs["action_mask"]).any():
            obs, _, terminated, truncated, info = env.step(agent.act(obs))
            curve.extend(info["local_curve"]["coverage"].tolist())
            if terminated or truncated:
                break
        curve = curve[: max_local_steps + 1]
        curve += [info["coverage"]] * (max_local_steps + 1 - len(curve))
        out.append(float(np.mean(curve)))
    return out


UPDATE_COLUMNS = [
    "update",
    "episodes",
    "samples",
    "mean_return",
    "mean_coverage",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "kl_ref",
    "clipfrac",
    "explained_variance",
    "epochs",
    "val_auc",
    "val_steps_to_95",
    "seconds",
]
EPISODE_COLUMNS = [
    "episode",
    "update",
    "scene",
    "category",
    "return",
    "steps",
    "local_steps",
    "coverage",
    "symmetry",
]


def _append_csv(path: Path, columns: list[str], row: dict) -> None:
    """Append ``row`` to the log ``path`` (its header first if the file is new).

    Appending is the one write of a run that is not atomic (rewriting a growing log on every row
    would be): an interruption may leave a last line cut short, which :func:`truncate_csv` drops
    when the run resumes, before anything is appended again.
    """
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)


def truncate_csv(path: Path, columns: list[str], key: str, last: int) -> None:
    """Keep the rows of the log ``path`` with ``key <= last``, rewritten atomically.

    Drops the rows written after the checkpoint we resume from and a last line that an
    interruption cut short (no line end); a file without a complete header gets just the header.

    Raises:
        ValueError: naming the file, if its header is not ``columns`` or a complete row does not
            fit it (not a log of this run).
    """
    if not path.exists():
        return
    with path.open(newline="") as f:
        text = f.read()
    complete = text[: text.rfind("\n") + 1]  # a line without its end was cut short
    reader = csv.DictReader(io.StringIO(complete))
    header = reader.fieldnames
    if header is not None and list(header) != columns:
        raise ValueError(f"{path}: header must be {columns}, got {header}: not a log of this run")
    rows = []
    for row in reader:
        if None in row or None in row.values():
            raise ValueError(
                f"{path}: line {reader.line_num} does not have the header's "
                f"{len(columns)} fields: not a log this run wrote"
            )
        try:
            if int(row[key]) <= last:
                rows.append(row)
        except ValueError:
            raise ValueError(
                f"{path}: line {reader.line_num}: column {key!r} must be an integer, "
                f"got {row[key]!r}"
            ) from None
    with atomic_open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)


def _warm_start(agent: CsoAgent, config: TrainConfig, gen: torch.Generator, progress: bool) -> dict:
    """Behaviour cloning of ``config.bc_policy`` on ``config.bc_episodes`` training episodes."""
    from tqdm.auto import tqdm

    from ..exploration.policies import make_policy
    from .imitation import behaviour_cloning, collect_demonstrations

    t0 = time.perf_counter()
    teacher = make_policy(config.bc_policy, seed=config.seed)
    env = make_env(
        env_config(
            config.max_local_steps, config.random_start, map_channels=False, sensor=config.sensor
        )
    )
    episodes = [
        (bc_scene(config, k).floorplan(), config.seed * 1_000_003 + 1_000_000 + k)
        for k in range(config.bc_episodes)
    ]
    with tqdm(
        total=len(episodes),
        desc=f"imitate {config.bc_policy}",
        unit="ep",
        disable=not progress,
        file=sys.stderr,
    ) as bar:
        demos = collect_demonstrations(env, teacher, episodes, on_episode=lambda: bar.update(1))
    stats = behaviour_cloning(agent, demos, epochs=config.bc_epochs, generator=gen)
    return {"teacher": config.bc_policy, **stats, "seconds": time.perf_counter() - t0}


# ----------------------------------------------------------------------------------------------
# The run: its state, the steps of train(), checkpoints and --resume

#: Where ``--resume`` continues from, and the two logs of a run.
LATEST, TRAIN_LOG, EPISODES_LOG = "latest", "train_log.csv", "episodes.csv"
#: Settings ``--resume`` may change: ``episodes`` may grow (see :func:`resume_config`), and when
#: to save changes no result.
RESUMABLE_CHANGES = ("episodes", "checkpoint_every", "workers", "update_threads")


@dataclass
class _Run:
    """What a training run carries from one update to the next (and ``latest/`` saves)."""

    config: TrainConfig
    agent: CsoAgent
    optimizer: torch.optim.Optimizer
    gen: torch.Generator
    """action sampling and minibatch shuffles"""
    out: Path
    command: str
    update: int = 0
    """PPO updates done"""
    best_val: float = -1.0
    """best validation coverage AUC so far (the weights in ``out/agent.pt``)"""
    initial_val: float | None = None
    """validation AUC of the weights before the first update"""
    bc_stats: dict = field(default_factory=dict)
    reference: CsoAgent | None = None
    """the frozen policy of ``ppo.kl_ref_coef``'s penalty: the weights PPO starts from"""
    dagger_stats: list = field(default_factory=list)
    """one row per DAgger round (:func:`_dagger_stage`)"""
    search_stats: list = field(default_factory=list)
    """one row per search generation (:func:`_search_stage`)"""
    seconds: float = 0.0
    """training time of the updates done"""

    def extra(self) -> dict:
        """The entries of a checkpoint's ``config.json`` besides the agent's architecture."""
        return {
            "train": self.config.to_dict(),
            "command": self.command,
            "kind": "cso-ppo",
            "val_auc_initial": self.initial_val,
            "val_metric": self.config.val_metric,
            "bc": self.bc_stats,
            "dagger": self.dagger_stats,
            "search": self.search_stats,
        }


#: The keys of ``latest/train_state.pt`` a resumed run needs (:func:`_save_latest` writes them).
RESUME_KEYS = ("optimizer", "generator", "update", "best_val", "seconds")


def _load_resume_state(latest: Path) -> tuple[CsoAgent, dict]:
    """:func:`load_train_state` of ``latest``, refusing a state without a :data:`RESUME_KEYS`."""
    return load_train_state(latest, required=RESUME_KEYS)


def has_checkpoint(out: str | Path) -> bool:
    """Whether the run folder ``out`` holds a checkpoint to resume (``latest/train_state.pt``)."""
    return (Path(out) / LATEST / TRAIN_STATE_FILE).is_file()


def stored_config(out: str | Path) -> TrainConfig | None:
    """The settings of the run in ``out`` (those of its ``latest/`` checkpoint; None if none)."""
    if not has_checkpoint(out):
        return None
    _, state = _load_resume_state(Path(out) / LATEST)
    return _stored_train_config(Path(out) / LATEST, state)


def _stored_train_config(latest: Path, state: dict) -> TrainConfig:
    if "train" in state:
        return TrainConfig.from_dict(state["train"], f"{latest / TRAIN_STATE_FILE}: 'train'")
    # A checkpoint from before the settings lived in train_state.pt: those of its config.json.
    where = f"{latest / 'config.json'}: 'train'"
    return TrainConfig.from_dict(read_config(latest).get("train"), where)


def _flat(d: dict, prefix: str = "") -> dict:
    """``{"ppo": {"gamma": 0.99}}`` -> ``{"ppo.gamma": 0.99}``."""
    out = {}
    for key, value in d.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def resume_config(stored: TrainConfig, given: TrainConfig) -> TrainConfig:
    """The settings a resumed run continues with: ``stored``, checked against ``given``.

    A resumed run is the stored run, continued: any other setting that differs would silently be
    ignored or would make the run a mix of two. So:

    - ``episodes`` may grow: the run is extended, with a warning (the learning-rate annealing and
      the curriculum follow the new budget from the next update on, so the result differs from a
      run planned that long from the start); it may not shrink;
    - ``checkpoint_every`` may change (when to save changes no result);
    - any other difference raises.

    Raises:
        ValueError: naming every differing field with its stored and given values.
    """
    a, b = _flat(stored.to_dict()), _flat(given.to_dict())
    differ = [k for k in a if a[k] != b.get(k)]
    refused = [k for k in differ if k not in RESUMABLE_CHANGES]
    if given.episodes < stored.episodes:
        refused.insert(0, "episodes")
    if refused:
        fields = "; ".join(f"{k}: stored {a[k]!r}, given {b.get(k)!r}" for k in refused)
        raise ValueError(
            f"cannot resume with settings that differ from the stored run's ({fields}); a resumed "
            "run keeps its settings, except that episodes may grow and checkpoint_every may "
            "change: pass the stored values, or start a new run in another folder"
        )
    if given.episodes > stored.episodes:
        warnings.warn(
            f"resume extends the run from {stored.episodes} to {given.episodes} episodes: the "
            "learning-rate annealing and the curriculum follow the new budget from here, so the "
            f"result differs from a run planned for {given.episodes} episodes",
            stacklevel=2,
        )
    config = TrainConfig.from_dict(stored.to_dict())
    config.episodes, config.checkpoint_every = given.episodes, given.checkpoint_every
    return config


def _prepare_run(out: Path, resume: bool) -> bool:
    """Check the run folder ``out`` before any work; return whether to resume from it.

    A new run needs a folder without a run in it; ``resume`` needs an existing folder. A resumed
    folder without a checkpoint (a run stopped before its first, e.g. in its warm start) starts
    from the beginning, with a warning.

    Raises:
        FileNotFoundError: ``resume`` and ``out`` does not exist.
        ValueError: ``out`` is a file, not writable or full; or a new run's ``out`` holds a run;
            or a resumed ``out`` holds logs but no checkpoint.
    """
    if resume and not out.exists():
        raise FileNotFoundError(f"nothing to resume: run folder {out} does not exist")
    check_output_dir(out, "out")
    logs = [name for name in (TRAIN_LOG, EPISODES_LOG) if (out / name).exists()]
    if has_checkpoint(out):
        if not resume:
            raise ValueError(
                f"{out} already holds a run ({LATEST}/{TRAIN_STATE_FILE}); use --resume or "
                "another --out"
            )
        return True
    if logs:
        raise ValueError(
            f"{out} already holds a run's logs ({', '.join(logs)}) but no checkpoint in "
            f"{LATEST}/ to resume from; remove them or use another --out"
        )
    if resume:
        warnings.warn(
            f"{out / LATEST} holds no checkpoint (the run stopped before its first): starting "
            "the run from the beginning",
            stacklevel=2,
        )
    return False


def _maybe_resume(config: TrainConfig, out: Path, resume: bool, command: str) -> _Run | None:
    """The run restored from ``out/latest`` (None unless ``resume``), its logs cut back to it."""
    if not resume:
        return None
    latest = out / LATEST
    agent, state = _load_resume_state(latest)
    path = latest / TRAIN_STATE_FILE
    config = resume_config(_stored_train_config(latest, state), config)
    agent.train()
    optimizer = make_optimizer(agent, config.ppo)
    _restore(path, "optimizer", lambda: optimizer.load_state_dict(state["optimizer"]))
    gen = torch.Generator().manual_seed(config.seed)
    _restore(path, "generator", lambda: gen.set_state(state["generator"]))
    run = _Run(
        config,
        agent,
        optimizer,
        gen,
        out,
        command,
        update=_count(state, "update", path),
        best_val=_real(state, "best_val", path),
        initial_val=state.get("val_auc_initial"),
        bc_stats=state.get("bc", {}),
        seconds=_real(state, "seconds", path),
    )
    truncate_csv(out / TRAIN_LOG, UPDATE_COLUMNS, "update", run.update)
    truncate_csv(out / EPISODES_LOG, EPISODE_COLUMNS, "update", run.update)
    return run


def _restore(path: Path, key: str, load) -> None:
    """Run ``load()`` (which restores ``state[key]``); ValueError naming the file and the key
    when the saved value does not fit (another architecture, a damaged file)."""
    try:
        load()
    except (ValueError, KeyError, TypeError, RuntimeError) as err:
        detail = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{path}: key {key!r} does not restore this run: {detail}") from None


def _count(state: dict, key: str, path: Path) -> int:
    """``state[key]`` as an int >= 0 (a counter), or ValueError naming the file and the key."""
    value = state[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{path}: key {key!r} must be an int >= 0, got {value!r}")
    return value


def _real(state: dict, key: str, path: Path) -> float:
    """``state[key]`` as a float (not NaN), or ValueError naming the file and the key."""
    value = state[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or value != value:
        raise ValueError(f"{path}: key {key!r} must be a number, got {value!r}")
    return float(value)


def _new_run(config: TrainConfig, out: Path, command: str, progress: bool) -> _Run:
    """A run from update 0: seeded initial weights, optionally warm-started (``bc_policy``)."""
    gen = torch.Generator().manual_seed(config.seed)
    torch.manual_seed(config.seed)
    agent = CsoAgent(config.agent)
    optimizer = make_optimizer(agent, config.ppo)
    run = _Run(config, agent, optimizer, gen, out, command)
    if config.bc_policy:
        run.bc_stats = _warm_start(agent, config, gen, progress)
    if config.search_generations:
        run.search_stats = _search_stage(run, progress)
    if config.dagger_rounds:
        run.dagger_stats = _dagger_stage(run, progress)
    return run


SEARCH_DIR, SEARCH_LOG = "search", "search_log.csv"
SEARCH_COLUMNS = ["generation", "mean_a", "mean_b", "std_a", "std_b", "best_model_steps"]
SEARCH_COLUMNS += ["mean_model_steps", "decisions", "val_steps_to_95", "kept", "seconds"]


def search_episodes(config: TrainConfig, generation: int) -> list[tuple[Scene, int]]:
    """The ``(scene, reset seed)`` training episodes of search generation ``generation``
    (1-based), shared by its candidates: a stream apart from every other stage's."""
    out = []
    for k in range(config.search_episodes):
        index = 4_000_000 + 10_000 * generation + k
        rng = np.random.default_rng([config.seed, index])
        pool = scenes("train")
        out.append((pool[int(rng.integers(len(pool)))], config.seed * 1_000_003 + index))
    return out


def _search_stage(run: _Run, progress: bool) -> list[dict]:
    """The cross-entropy search of the blend's weights (:mod:`~.search`); leaves in
    ``run.agent`` the weights best on validation, those before the search included. Each
    generation is saved (``out/search/gen_<g>.json``) and reloaded by a restarted run."""
    import json

    from .dagger import validate_steps
    from .search import cem_generation, score_weights

    config, agent = run.config, run.agent
    folder = run.out / SEARCH_DIR
    folder.mkdir(parents=True, exist_ok=True)
    mean = agent.actor.prior_weights.detach().numpy().astype(float).copy()
    start = mean.copy()
    std = np.full(2, config.search_std)
    t0 = time.perf_counter()
    rows = []
    for g in range(1, config.search_generations + 1):
        path = folder / f"gen_{g}.json"
        if path.exists():
            saved = json.loads(path.read_text())
            if "seconds" not in saved:
                warnings.warn(
                    f"{path} has no 'seconds' (written before a generation recorded its time): "
                    "the run's wall time leaves this generation's out",
                    stacklevel=2,
                )
            t0 -= saved.get("seconds", 0.0)  # the generation's own time counts, not the reload's
            new_mean, new_std = np.asarray(saved["mean"]), np.asarray(saved["std"])
            scores = np.asarray(saved["scores"])
            record = saved
        else:
            rng = np.random.default_rng([config.seed, 5_000_000 + g])
            started = time.perf_counter()
            episodes = search_episodes(config, g)
            counted = []

            def score(c, e=episodes, counted=counted):
                steps, decisions = score_weights(agent, c, e, config.sensor, config.workers)
                counted.append(decisions)
                return steps

            new_mean, new_std, cands, scores = cem_generation(
                mean, std, rng, config.search_population, score
            )
            record = dict(
                mean=new_mean.tolist(),
                std=new_std.tolist(),
                candidates=cands.tolist(),
                scores=scores.tolist(),
                decisions=int(sum(counted)),
                seconds=time.perf_counter() - started,
            )
            path.write_text(json.dumps(record))
        row = dict(
            generation=g,
            mean_a=float(new_mean[0]),
            mean_b=float(new_mean[1]),
            std_a=float(new_std[0]),
            std_b=float(new_std[1]),
            best_model_steps=float(scores.min()),
            mean_model_steps=float(scores[0]),
            decisions=record["decisions"],
            val_steps_to_95="",
            kept="",
            seconds=time.perf_counter() - t0,
        )
        mean, std = new_mean, new_std
        rows.append(row)
        if progress:
            print(
                f"search generation {g}: weights ({mean[0]:.2f}, {mean[1]:.2f}), candidate "
                f"steps {scores.min():.0f} to {scores.max():.0f}, {row['seconds']:.0f} s",
                file=sys.stderr,
            )
    val = validation_scenes(config.dagger_val_scenes)
    results = {}
    for name, weights in (("start", start), ("searched", mean)):
        with torch.no_grad():
            agent.actor.prior_weights.copy_(torch.as_tensor(weights, dtype=torch.float32))
        results[name], _ = validate_steps(agent, val, config.sensor, config.workers)
    kept = "searched" if results["searched"] < results["start"] else "start"
    with torch.no_grad():
        weights = mean if kept == "searched" else start
        agent.actor.prior_weights.copy_(torch.as_tensor(weights, dtype=torch.float32))
    rows[-1].update(val_steps_to_95=results["searched"], kept=kept)
    rows.append(
        dict(
            generation=0,
            mean_a=float(start[0]),
            mean_b=float(start[1]),
            val_steps_to_95=results["start"],
            kept="start" if kept == "start" else "",
            seconds=time.perf_counter() - t0,
        )
    )
    for row in rows:
        _append_csv(run.out / SEARCH_LOG, SEARCH_COLUMNS, row)
    return rows


#: The folder of the KL penalty's reference weights in a run.
REFERENCE = "reference"
#: The DAgger stage's folder in a run, and its log.
DAGGER_DIR, DAGGER_LOG = "dagger", "dagger_log.csv"
DAGGER_COLUMNS = [
    "round",
    "labels",
    "labels_total",
    "agreement",
    "bc_accuracy",
    "bc_loss",
    "val_steps_to_95",
    "best",
    "seconds",
]


def dagger_episode(config: TrainConfig, round_: int, k: int) -> tuple[Scene, int, int]:
    """``(scene, reset seed, sampling seed)`` of the ``k``-th labelled episode of DAgger round
    ``round_`` (1-based): a stream apart from the PPO and warm-start episodes."""
    index = 2_000_000 + 10_000 * round_ + k
    rng = np.random.default_rng([config.seed, index])
    pool = scenes("train")
    return pool[int(rng.integers(len(pool)))], config.seed * 1_000_003 + index, index


def _dagger_stage(run: _Run, progress: bool) -> list[dict]:
    """DAgger rounds (:mod:`~.dagger`); leaves the best round's weights in ``run.agent``.

    Each round's labels and weights are saved under ``out/dagger/``; a run restarted in the
    same folder (same settings, checked) reloads the rounds it finds instead of redoing them.
    """
    import json

    from .checkpoint import load_agent
    from .dagger import label_episodes, load_labels, save_labels, validate_steps
    from .imitation import behaviour_cloning, merge_demos

    config, agent = run.config, run.agent
    folder = run.out / DAGGER_DIR
    folder.mkdir(parents=True, exist_ok=True)
    stamp = folder / "config.json"
    settings = json.dumps(config.to_dict(), sort_keys=True)
    if stamp.exists() and stamp.read_text() != settings:
        raise ValueError(
            f"{folder} holds DAgger rounds of a run with other settings; remove it or use "
            "another --out"
        )
    stamp.write_text(settings)
    val = validation_scenes(config.dagger_val_scenes)
    t0 = time.perf_counter()
    best_val, _ = validate_steps(agent, val, config.sensor, config.workers)
    best_state = {k: v.clone() for k, v in agent.state_dict().items()}
    rows = [
        dict(
            round=0,
            labels=0,
            labels_total=0,
            val_steps_to_95=best_val,
            best=True,
            seconds=time.perf_counter() - t0,
        )
    ]
    _append_csv(run.out / DAGGER_LOG, DAGGER_COLUMNS, rows[0])
    data: list[dict] = []
    for r in range(1, config.dagger_rounds + 1):
        labels_path, weights = folder / f"labels_{r}.pt", folder / f"round_{r}"
        if labels_path.exists():
            part = load_labels(labels_path)
        else:
            episodes = [dagger_episode(config, r, k) for k in range(config.dagger_episodes)]
            part = label_episodes(
                agent,
                config.dagger_expert,
                episodes,
                config.sensor,
                config.max_local_steps,
                config.dagger_beta,
                config.workers,
            )
            save_labels(labels_path, part)
        data.append(part)
        if (weights / "config.json").exists():
            fitted, _ = load_agent(weights)
            agent.load_state_dict(fitted.state_dict())
            fit = {}
        else:
            fit = behaviour_cloning(
                agent,
                merge_demos(*data),
                epochs=config.dagger_epochs,
                generator=torch.Generator().manual_seed(config.seed * 1_000_003 + r),
            )
            save_checkpoint(weights, agent, {"dagger_round": r})
        score, _ = validate_steps(agent, val, config.sensor, config.workers)
        row = dict(
            round=r,
            labels=len(part["actions"]),
            labels_total=sum(len(p["actions"]) for p in data),
            agreement=float((part["driven"] == part["actions"]).float().mean()),
            bc_accuracy=fit.get("bc_accuracy", ""),
            bc_loss=fit.get("bc_loss", ""),
            val_steps_to_95=score,
            best=score < best_val,
            seconds=time.perf_counter() - t0,
        )
        if score < best_val:
            best_val, best_state = score, {k: v.clone() for k, v in agent.state_dict().items()}
        _append_csv(run.out / DAGGER_LOG, DAGGER_COLUMNS, row)
        rows.append(row)
        if progress:
            print(
                f"DAgger round {r}: {row['labels']} labels ({row['labels_total']} in all), "
                f"validation steps to 95 % {score:.1f} (best {best_val:.1f}), "
                f"{row['seconds']:.0f} s",
                file=sys.stderr,
            )
    agent.load_state_dict(best_state)
    return rows


def _validate(run: _Run, val_list: list[Scene]) -> float:
    """The validation score of the deterministic policy, higher is better: the mean coverage
    AUC, or minus the mean steps to 95 % (``val_metric``)."""
    run.agent.eval()
    if run.config.val_metric == "steps_to_95":
        from .dagger import validate_steps

        steps, _ = validate_steps(run.agent, val_list, run.config.sensor, run.config.workers)
        val = -steps
    else:
        val = float(
            np.mean(
                evaluate_policy(
                    run.agent, val_list, run.config.val_max_local_steps, run.config.sensor
                )
            )
        )
    run.agent.train()
    return val


def _validate_initial(run: _Run, val_list: list[Scene]) -> None:
    """The untrained (or warm-started) weights are the first best: PPO must beat them."""
    run.best_val = run.initial_val = _validate(run, val_list)
    save_checkpoint(run.out, run.agent, {**run.extra(), "update": 0, "val_auc": run.best_val})


def _rollout_env(config: TrainConfig):
    """This worker's training env (:func:`~cso_tutorial.exploration.factory.shared_env`)."""
    cfg = env_config(
        config.max_local_steps, config.random_start, sensor=config.sensor, reward=config.reward
    )
    return shared_env(cfg, model=config.rollouts == "model")


def _training_episode(config: TrainConfig, agent: CsoAgent, env, episode: int):
    """Training episode ``episode`` into its own buffer: ``(buffer, episode row)``; not valued
    yet (:func:`value_episode`: the row's ``bootstrap``)."""
    scene = scene_for_episode(config, episode)
    plan = scene.floorplan()
    symmetry = 0
    if config.augment:
        symmetry = int(np.random.default_rng([config.seed, episode, 8]).integers(8))
        plan = plan.transformed(symmetry)
    buffer = RolloutBuffer()
    row = run_training_episode(
        env,
        agent,
        plan,
        reset_seed(config.seed, episode),
        buffer,
        episode_generator(config.seed, episode),
        config.ppo.gamma,
        config.reward_scale,
        config.gamma_per_local_step,
        privileged=config.critic_input == "privileged",
        value=False,
    )
    row.update(episode=episode, scene=scene.name, category=scene.category, symmetry=symmetry)
    return buffer, row


# What a forked pool worker inherits besides its job: the run and the critic's pending epochs
# (set just before the pool forks, cleared after; nothing of them is pickled).
_FORKED: dict = {}


def _pool_job(job: tuple):
    """A rollout worker's job: ``("episode", config, actor state, k)``, training episode ``k``
    (the agent rebuilt from its state, the worker's env); or ``("critic",)``, the pending
    critic epochs on the inherited run (:func:`_run_critic`)."""
    torch.set_num_threads(1)
    if job[0] == "critic":
        return _run_critic(_FORKED["run"], _FORKED["critic"])
    _, config, agent_state, episode = job
    agent = CsoAgent(config.agent)
    agent.load_state_dict(agent_state)
    return _training_episode(config, agent, _rollout_env(config), episode)


def _run_critic(run: _Run, critic: CriticUpdate) -> tuple[dict, list[dict], dict]:
    """Run ``critic``'s epochs on the run's agent and optimiser: ``(critic weights, the
    optimiser's state of each critic parameter, {"value_loss"})``."""
    stats = critic.run(run.agent, run.optimizer)
    states = [run.optimizer.state[p] for p in run.agent.critic.parameters()]
    return run.agent.critic.state_dict(), states, stats


def _merge_critic(run: _Run, result: tuple[dict, list[dict], dict]) -> dict:
    """Take a worker's :func:`_run_critic` result into the run; its statistics."""
    weights, states, stats = result
    run.agent.critic.load_state_dict(weights)
    for p, state in zip(run.agent.critic.parameters(), states, strict=True):
        run.optimizer.state[p] = state
    return stats


def _collect_rollouts(
    run: _Run, env, update: int, bar, critic: CriticUpdate | None = None
) -> tuple[RolloutBuffer, list[dict], dict | None]:
    """The transitions of update ``update``'s episodes, valued, each logged to
    ``episodes.csv``, and the statistics of ``critic`` (the last update's pending critic
    epochs, only with ``workers > 1``; None: none).

    The episodes run in ``config.workers`` processes (the same transitions for any number, at
    one update thread); ``critic`` runs in one of them beside the episodes (they only need the
    actor), then the episodes are valued by the updated critic, as if it had run first.
    """
    import multiprocessing as mp

    config = run.config
    first = (update - 1) * config.episodes_per_update
    episodes = range(first, min(first + config.episodes_per_update, config.episodes))
    critic_stats = None
    if config.workers > 1 and len(episodes) + (critic is not None) > 1:
        state = {k: v.detach().clone() for k, v in run.agent.state_dict().items()}
        # Longest first (by scene size): a worker that gets a small scene last idles less while
        # the other finishes a large one. The results come back in episode order.
        rank = {c: k for k, c in enumerate(SIZE_CATEGORIES)}  # smallest first
        order = sorted(episodes, key=lambda e: -rank[scene_for_episode(config, e).category])
        jobs = [("critic",)] if critic is not None else []
        jobs += [("episode", config, state, e) for e in order]
        _FORKED.update(run=run, critic=critic)
        try:
            with mp.get_context("fork").Pool(min(config.workers, len(jobs))) as pool:
                out = pool.map(_pool_job, jobs, chunksize=1)
        finally:
            _FORKED.clear()
        if critic is not None:
            critic_stats = _merge_critic(run, out.pop(0))
        done = dict(zip(order, out, strict=True))
        results = [done[e] for e in episodes]
    else:  # one worker: train() ran the critic's epochs right after the actor's
        results = [_training_episode(config, run.agent, env, e) for e in episodes]
    buffer = RolloutBuffer()
    rows = []
    torch.set_num_threads(config.update_threads)
    try:
        for part, row in results:
            value_episode(run.agent, part, 0, row.pop("bootstrap"))
            for name in ("obs", "actions", "logprobs", "rewards", "dones", "values", "discounts"):
                getattr(buffer, name).extend(getattr(part, name))
            row["update"] = update
            _append_csv(run.out / EPISODES_LOG, EPISODE_COLUMNS, row)
            rows.append(row)
            bar.update(1)
    finally:
        torch.set_num_threads(1)
    return buffer, rows, critic_stats


def _run_critic_here(run: _Run, critic: CriticUpdate) -> dict:
    """Run ``critic``'s epochs in this process, on ``config.update_threads`` threads."""
    torch.set_num_threads(run.config.update_threads)
    try:
        return critic.run(run.agent, run.optimizer)
    finally:
        torch.set_num_threads(1)


def _update(run: _Run, buffer: RolloutBuffer) -> tuple[dict, CriticUpdate | None]:
    """The actor's side of one PPO update on ``buffer`` and the critic's, still to run
    (:class:`~.ppo.CriticUpdate`); none for a single transition."""
    if len(buffer) <= 1:
        return {}, None
    torch.set_num_threads(run.config.update_threads)
    try:
        return _ppo_update(run, buffer)
    finally:
        torch.set_num_threads(1)


def _ppo_update(run: _Run, buffer: RolloutBuffer) -> tuple[dict, CriticUpdate]:
    rollout = buffer.stacked()
    rollout["sizes"] = rollout["obs"]["node_mask"].sum(-1)  # for ppo.bucket_minibatches
    return ppo_update(
        run.agent,
        run.optimizer,
        rollout,
        torch.zeros(1),
        run.config.ppo,
        generator=run.gen,
        reference=run.reference,
        defer_critic=True,
    )


def _validate_and_keep_best(run: _Run, val_list: list[Scene], update: int) -> float:
    """Validate; save the weights as ``out/agent.pt`` if they beat the best so far."""
    val = _validate(run, val_list)
    if val > run.best_val:
        run.best_val = val
        save_checkpoint(run.out, run.agent, {**run.extra(), "update": update, "val_auc": val})
    return val


def _save_latest(run: _Run) -> None:
    """Checkpoint the run in ``out/latest`` (what ``--resume`` continues from)."""
    save_checkpoint(
        run.out / LATEST,
        run.agent,
        {**run.extra(), "update": run.update},
        train_state={
            "optimizer": run.optimizer.state_dict(),
            "generator": run.gen.get_state(),
            "update": run.update,
            "best_val": run.best_val,
            "seconds": run.seconds,
            "val_auc_initial": run.initial_val,
            "bc": run.bc_stats,
            "train": run.config.to_dict(),
        },
    )


def train(
    config: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
) -> Path:
    """Run (or resume) a training run into ``out``; returns the folder.

    The steps: check the folder (:func:`_prepare_run`), restore the run (:func:`_maybe_resume`)
    or start one (:func:`_new_run`, then the initial validation and a first checkpoint), then per
    update collect episodes (:func:`_collect_rollouts`), run PPO (:func:`_update`), validate
    (:func:`_validate_and_keep_best`), log, and checkpoint (:func:`_save_latest`).

    Args:
        config: the run's settings; on resume they must match the stored ones, except that
            ``episodes`` may grow (see :func:`resume_config`).
        out: output folder (see the module docstring).
        resume: continue from ``out/latest`` (or start from the beginning if the run stopped
            before its first checkpoint).
        progress: show a tqdm progress bar over episodes.
        command: the command line, stored in ``config.json``.

    Raises:
        FileNotFoundError: ``resume`` and ``out`` does not exist.
        ValueError: ``out`` is unusable or holds another run, or the settings differ from the
            resumed run's (all before any training).
    """
    from tqdm.auto import tqdm

    torch.set_num_threads(1)
    out = Path(out)
    resume = _prepare_run(out, resume)
    run = _maybe_resume(config, out, resume, command or "") or _new_run(
        config, out, command or "", progress
    )
    config = run.config
    cfg = env_config(
        config.max_local_steps, config.random_start, sensor=config.sensor, reward=config.reward
    )
    env = make_env(cfg, model=config.rollouts == "model")
    val_list = validation_scenes(config.val_scenes) if config.val_every else []
    if config.ppo.kl_ref_coef > 0:  # the penalty's reference: the weights PPO starts from
        from .checkpoint import load_agent

        if not resume:
            save_checkpoint(out / REFERENCE, run.agent, {"reference_of": "ppo.kl_ref_coef"})
        run.reference, _ = load_agent(out / REFERENCE)
    if not resume:
        if val_list:
            _validate_initial(run, val_list)
        _save_latest(run)  # update 0: from here on --resume always has a checkpoint
    n_updates = config.num_updates
    t0 = time.perf_counter() - run.seconds
    with tqdm(
        total=config.episodes,
        initial=run.update * config.episodes_per_update,
        desc="train-cso",
        unit="ep",
        disable=not progress,
        file=sys.stderr,
    ) as bar:
        pending = None  # (critic epochs, log row) of the last update, run beside the episodes
        for update in range(run.update + 1, n_updates + 1):
            set_progress(run.optimizer, config.ppo, 1.0 - (update - 1) / n_updates)
            buffer, rows, critic_stats = _collect_rollouts(
                run, env, update, bar, pending[0] if pending else None
            )
            if pending:
                _append_csv(out / TRAIN_LOG, UPDATE_COLUMNS, {**pending[1], **critic_stats})
                pending = None
            stats, critic = _update(run, buffer)
            log = {
                "update": update,
                "episodes": rows[-1]["episode"] + 1,
                "samples": len(buffer),
                "mean_return": float(np.mean([r["return"] for r in rows])),
                "mean_coverage": float(np.mean([r["coverage"] for r in rows])),
                **stats,
                "val_auc": "",
                "val_steps_to_95": "",
            }
            validate = config.val_every and (update % config.val_every == 0 or update == n_updates)
            save = update == 1 or update % config.checkpoint_every == 0 or update == n_updates
            if critic is not None and (config.workers == 1 or validate or save):
                log.update(_run_critic_here(run, critic))  # checkpoints hold a whole update
                critic = None
            if validate:
                score = _validate_and_keep_best(run, val_list, update)
                if config.val_metric == "steps_to_95":
                    log["val_steps_to_95"] = -score
                else:
                    log["val_auc"] = score
            log["seconds"] = time.perf_counter() - t0
            if critic is None:
                _append_csv(out / TRAIN_LOG, UPDATE_COLUMNS, log)
            else:  # written once its critic epochs have run, beside the next episodes
                pending = (critic, log)
            bar.set_postfix(
                ret=f"{log['mean_return']:.2f}",
                cov=f"{log['mean_coverage']:.2f}",
                kl=f"{stats.get('approx_kl', float('nan')):.3f}",
            )
            run.update, run.seconds = update, log["seconds"]
            if save:
                _save_latest(run)
    if not config.val_every:
        save_checkpoint(out, run.agent, {**run.extra(), "update": n_updates})
    return out
