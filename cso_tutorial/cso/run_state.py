"""A ``train-cso`` run's state, logs and resume: a new run (with its warm start), a stored run
restored bit for bit, the checks a resume makes.
"""

from __future__ import annotations

import csv
import io
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import torch

from ..exploration.factory import make_env
from ..files import atomic_open, check_output_dir
from .agents import CsoAgent
from .checkpoint import TRAIN_STATE_FILE, load_train_state, read_config
from .episodes import bc_scene, env_config
from .ppo import (
    make_optimizer,
)
from .train_config import TrainConfig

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


def append_csv(path: Path, columns: list[str], row: dict) -> None:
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
class TrainRun:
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
    """one row per DAgger round (:func:`dagger_stage`)"""
    search_stats: list = field(default_factory=list)
    """one row per search generation (:func:`search_stage`)"""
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


#: The keys of ``latest/train_state.pt`` a resumed run needs (:func:`save_latest` writes them).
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


def prepare_run(out: Path, resume: bool) -> bool:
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


def maybe_resume(config: TrainConfig, out: Path, resume: bool, command: str) -> TrainRun | None:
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
    run = TrainRun(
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


def new_run(config: TrainConfig, out: Path, command: str, progress: bool) -> TrainRun:
    """A run from update 0: seeded initial weights, optionally warm-started (``bc_policy``);
    the stages before PPO follow (:func:`~.stages.stages_before_ppo`)."""
    gen = torch.Generator().manual_seed(config.seed)
    torch.manual_seed(config.seed)
    agent = CsoAgent(config.agent)
    optimizer = make_optimizer(agent, config.ppo)
    run = TrainRun(config, agent, optimizer, gen, out, command)
    if config.bc_policy:
        run.bc_stats = _warm_start(agent, config, gen, progress)
    return run
