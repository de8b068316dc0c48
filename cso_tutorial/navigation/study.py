"""The PPO vs A2C study of the short-range paper with stable-baselines3, resumable and logged.

One *run* is (env, reward mode, configuration, seed). :func:`train_run` trains it with SB3 on a
``DummyVecEnv`` (the envs are cheap, so one process steps them faster than subprocesses would),
writes the learning curve to ``curve.csv`` and checkpoints the model and its counters (the
callbacks of :mod:`~cso_tutorial.navigation.callbacks`) so that ``resume=True`` carries on where a
killed run stopped, and finally evaluates the policy on fixed seeded episodes
(:func:`evaluate_model`), both with its mean action (deterministic) and with sampled actions as in
training (torch seeded per episode).

Configurations (:data:`CONFIGS`), side by side, as a fair comparison needs (A2C's defaults suit
sparse rewards poorly):

* ``ppo_table1``: PPO with the paper's Table I values (n_steps 2279 with batch 64 leaves a
  truncated mini-batch; SB3 warns, as it did for the authors).
* ``ppo_default``: PPO with SB3's defaults.
* ``ppo_anneal``: PPO with SB3's defaults but the learning rate decayed linearly from 3e-4 to 0
  over the run (CleanRL's default), against the late-training collapse of a constant rate.
* ``a2c_default``: A2C with SB3's defaults (5-step returns, RMSprop, no advantage normalisation).
* ``a2c_tuned``: A2C with longer rollouts (64 steps), GAE 0.95, Adam and normalised advantages:
  5-step bootstrapped returns hardly carry a sparse goal reward back to the start, which is the
  usual reason A2C "never reaches the goal".

Curriculum (``curriculum=True``, the paper's phases of growing difficulty, section III.C.3): the
complex env starts with goals 1-3 m away, then 1-6 m after a third of the budget, then the full
1-10 m after two thirds (:class:`~cso_tutorial.navigation.callbacks.GoalCurriculum`).

Model zips are loaded by :func:`load_model` (:mod:`~cso_tutorial.navigation.checkpoints`),
which never unpickles their contents: a crafted zip cannot run code.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from ..files import atomic_open, atomic_path, atomic_write_text
from . import ENV_IDS
from .checkpoints import LinearDecay, load_model
from .evaluate import evaluate, results_table, summarise

#: SB3 class name and keyword arguments of each configuration.
CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "ppo_table1": (
        "PPO",
        {
            "learning_rate": 1.177e-4,
            "n_steps": 2279,
            "batch_size": 64,
            "gamma": 0.9880615,
            "clip_range": 0.1482,
            "gae_lambda": 0.9435888,
            "ent_coef": 9.68e-5,
            "vf_coef": 0.6330533,
        },
    ),
    "ppo_default": ("PPO", {}),
    "ppo_anneal": ("PPO", {"learning_rate": "linear:3e-4"}),
    "a2c_default": ("A2C", {}),
    "a2c_tuned": (
        "A2C",
        {
            "n_steps": 64,
            "gae_lambda": 0.95,
            "learning_rate": 3e-4,
            "use_rms_prop": False,
            "normalize_advantage": True,
            "ent_coef": 0.0,
            "max_grad_norm": 0.5,
        },
    ),
}
ENVS = tuple(ENV_IDS)  # "complex", "simple"
#: Seeds of the fixed evaluation episodes (never used by a training env's reset).
EVAL_SEED0 = 1_000_000
#: Seeds of the validation episodes that pick the best checkpoint (disjoint from the test seeds).
VALID_SEED0 = 2_000_000
#: Goal-distance phases of the curriculum: (fraction of the budget where it starts, (min, max) m).
CURRICULUM = ((0.0, (1.0, 3.0)), (1 / 3, (1.0, 6.0)), (2 / 3, (1.0, 10.0)))


@dataclass
class RunSpec:
    """One training run.

    Attributes:
        env: ``"simple"`` or ``"complex"``.
        config: A key of :data:`CONFIGS`.
        reward: ``"sparse"`` or ``"shaped"``.
        seed: Seed of the model and of the training envs.
        timesteps: Total environment steps.
        n_envs: Envs stepped together (``DummyVecEnv``).
        curriculum: Use :data:`CURRICULUM` (complex env only).
        eval_episodes: Fixed seeded evaluation episodes after training.
        log_every: Steps between learning-curve rows.
        checkpoint_every: Steps between checkpoints.
        select_every: Steps between validations of the current policy on ``select_episodes``
            seeded episodes (sampled actions, seeds from ``VALID_SEED0``, disjoint from the test
            seeds); the best one is kept as ``best_model.zip`` and evaluated beside the final
            model. 0 turns it off.
        select_episodes: Validation episodes per selection.
    """

    env: str
    config: str
    reward: str = "sparse"
    seed: int = 0
    timesteps: int = 100_000
    n_envs: int = 2
    curriculum: bool = False
    eval_episodes: int = 100
    log_every: int = 5_000
    checkpoint_every: int = 50_000
    select_every: int = 0
    select_episodes: int = 50
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.env not in ENVS:
            raise ValueError(f"env must be one of {ENVS}, got {self.env!r}")
        if self.config not in CONFIGS:
            raise ValueError(f"config must be one of {tuple(CONFIGS)}, got {self.config!r}")
        if self.reward not in ("sparse", "shaped"):
            raise ValueError(f"reward must be 'sparse' or 'shaped', got {self.reward!r}")
        if self.curriculum and self.env != "complex":
            raise ValueError("curriculum applies to env='complex' only")
        if self.timesteps < 1 or self.n_envs < 1 or self.eval_episodes < 1:
            raise ValueError("timesteps, n_envs and eval_episodes must be >= 1")

    @property
    def name(self) -> str:
        cur = "_curriculum" if self.curriculum else ""
        return f"{self.env}_{self.reward}_{self.config}{cur}_s{self.seed}"


def make_env(spec: RunSpec, **env_kwargs):
    """A gymnasium env of the run's kind and reward mode."""
    import gymnasium as gym

    return gym.make(ENV_IDS[spec.env], reward_mode=spec.reward, **env_kwargs)


def make_vec_env(spec: RunSpec):
    """``spec.n_envs`` Monitor-wrapped envs in a ``DummyVecEnv``, seeded from ``spec.seed``."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    return sb3_make_vec_env(
        lambda: make_env(spec),
        n_envs=spec.n_envs,
        seed=spec.seed,
        vec_env_cls=DummyVecEnv,
        monitor_kwargs={"info_keywords": ("is_success",)},
    )


def run_learning_rate(spec: RunSpec) -> float | LinearDecay | None:
    """The run's learning rate: a float, a :class:`LinearDecay` for ``"linear:<start>"``, or None
    for SB3's default (the configuration's value, overridden by ``spec.extra``)."""
    lr = (dict(CONFIGS[spec.config][1]) | spec.extra).get("learning_rate")
    if isinstance(lr, str) and lr.startswith("linear:"):
        return LinearDecay(float(lr.split(":", 1)[1]))
    return lr


def build_model(spec: RunSpec, env, device: str = "cpu"):
    """A fresh SB3 model of the run's configuration on ``env``."""
    import stable_baselines3 as sb3

    algo, kwargs = CONFIGS[spec.config]
    kwargs = dict(kwargs) | spec.extra
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = run_learning_rate(spec)
    return getattr(sb3, algo)("MlpPolicy", env, seed=spec.seed, device=device, verbose=0, **kwargs)


def evaluate_model(
    model,
    env_kind: str,
    episodes: int,
    reward: str = "sparse",
    layout_seed: int = 0,
    seed0: int = EVAL_SEED0,
    deterministic: bool = True,
) -> tuple[dict, list]:
    """Evaluation on ``episodes`` fixed seeds (``seed0``, ``seed0 + 1``, ...).

    ``deterministic=True`` drives the Gaussian policy's mean action; ``False`` samples actions as
    in training, with torch's generator seeded per episode (see
    :func:`~cso_tutorial.navigation.evaluate.run_episode`). ``layout_seed`` other than 0
    evaluates on held-out hospital layouts (complex env only). Returns
    :func:`~cso_tutorial.navigation.evaluate.summarise`'s dict and the episodes.
    """
    import gymnasium as gym

    kwargs = {"reward_mode": reward}
    if env_kind == "complex":
        kwargs["layout_seed"] = layout_seed
    env = gym.make(ENV_IDS[env_kind], **kwargs)
    results = evaluate(env, model, range(seed0, seed0 + episodes), deterministic)
    env.close()
    return summarise(results), results


def _evaluate_all(model, spec: RunSpec, report: dict, prefix: str) -> tuple[dict, list]:
    """Fill ``report[prefix + "eval..."]``: deterministic and stochastic, training layouts and (for
    the complex env) held-out layouts. Returns the deterministic summary and episodes."""
    summary, results = evaluate_model(model, spec.env, spec.eval_episodes, spec.reward)
    report[f"{prefix}eval"] = summary
    report[f"{prefix}eval_stochastic"], _ = evaluate_model(
        model, spec.env, spec.eval_episodes, spec.reward, deterministic=False
    )
    if spec.env == "complex":
        for mode, det in (("", True), ("_stochastic", False)):
            report[f"{prefix}eval_heldout_layouts{mode}"], _ = evaluate_model(
                model,
                spec.env,
                spec.eval_episodes,
                spec.reward,
                layout_seed=1000,
                deterministic=det,
            )
    return summary, results


#: Files of a run that a fresh (not resumed) start deletes.
STALE_FILES = (
    "curve.csv",
    "state.json",
    "eval.json",
    "best.json",
    "best_model.zip",
    "selection.csv",
)


@dataclass
class _Progress:
    """Where a run stands: steps done, training wall time (seconds), episodes finished."""

    timesteps: int = 0
    wall_s: float = 0.0
    episodes: int = 0


def _start_or_resume(spec: RunSpec, run_dir: Path, env, resume: bool, log) -> tuple[Any, _Progress]:
    """Step 1 of :func:`train_run`: the model to train, from the checkpoint or fresh.

    Resuming needs ``state.json`` and ``model.zip``; a fresh start deletes the run's
    :data:`STALE_FILES` first.
    """
    state_path = run_dir / "state.json"
    if resume and state_path.exists() and (run_dir / "model.zip").exists():
        state = json.loads(state_path.read_text())
        progress = _Progress(state["timesteps"], state["wall_s"], state["episodes"])
        model = load_model(run_dir / "model.zip", env=env, learning_rate=run_learning_rate(spec))
        log(f"{spec.name}: resuming at {progress.timesteps} steps ({progress.wall_s:.0f} s so far)")
        return model, progress
    if resume:
        log(f"{spec.name}: no checkpoint in {run_dir}, starting fresh")
    for stale in STALE_FILES:
        (run_dir / stale).unlink(missing_ok=True)
    return build_model(spec, env), _Progress()


def _learn(model, spec: RunSpec, run_dir: Path, progress: _Progress, progress_bar: bool) -> float:
    """Step 2 of :func:`train_run`: train the remaining steps with the study's callbacks.

    Returns:
        The run's training wall time in seconds (all sessions), as checkpointed.
    """
    from .callbacks import BestCheckpoint, Checkpointer, CurveLogger, GoalCurriculum

    curve = CurveLogger(
        run_dir / "curve.csv",
        spec.log_every,
        wall_offset=progress.wall_s,
        episodes=progress.episodes,
    )
    ckpt = Checkpointer(run_dir, spec.checkpoint_every, curve)
    callbacks = [curve, ckpt]
    if spec.curriculum:
        callbacks.append(GoalCurriculum(spec.timesteps, CURRICULUM))
    if spec.select_every > 0:
        callbacks.append(BestCheckpoint(run_dir, spec.select_every, partial(_validate, spec=spec)))
    remaining = spec.timesteps - progress.timesteps
    if remaining > 0:
        model.learn(
            remaining,
            callback=callbacks,
            reset_num_timesteps=progress.timesteps == 0,
            progress_bar=progress_bar,
        )
        curve.write_row()
        ckpt.save()
    state_path = run_dir / "state.json"
    return json.loads(state_path.read_text())["wall_s"] if state_path.exists() else progress.wall_s


def _validate(model, spec: RunSpec) -> float:
    """Success rate of ``model`` on the validation episodes (sampled actions)."""
    summary, _ = evaluate_model(
        model, spec.env, spec.select_episodes, spec.reward, seed0=VALID_SEED0, deterministic=False
    )
    return summary["success_rate"]


def _write_episodes(path: Path, results: list) -> None:
    """Per-episode results as a CSV table."""
    with atomic_open(path, "w", newline="") as fh:
        rows = results_table(results)
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def train_run(
    spec: RunSpec, out: str | Path, resume: bool = False, progress_bar: bool = False, log=print
) -> dict[str, Any]:
    """Train (or resume) one run into ``out/<spec.name>/`` and evaluate it.

    1. Load the checkpoint (``resume=True``) or build a fresh model.
    2. Train the remaining steps, logging the curve and checkpointing.
    3. Evaluate the final model and, if kept, the best validated one (:func:`_evaluate_all`).

    Files written: ``spec.json``, ``curve.csv``, ``model.zip``, ``state.json`` (checkpoint
    counters), ``eval.json`` (summary on the training layouts and, for the complex env, on 16
    held-out layouts) and ``eval_episodes.csv``; with ``select_every`` also ``best_model.zip``,
    ``best.json`` and ``selection.csv``.

    Returns:
        The ``eval.json`` content (with ``timesteps`` and ``train_wall_s``).
    """
    import torch

    torch.set_num_threads(1)
    run_dir = Path(out) / spec.name
    run_dir.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(spec)
    model, progress = _start_or_resume(spec, run_dir, env, resume, log)
    atomic_write_text(run_dir / "spec.json", json.dumps(asdict(spec), indent=1))
    wall = _learn(model, spec, run_dir, progress, progress_bar)
    report: dict[str, Any] = {
        "run": spec.name,
        "timesteps": int(model.num_timesteps),
        "train_wall_s": round(wall, 1),
    }
    summary, results = _evaluate_all(model, spec, report, "")
    best_path = run_dir / "best_model.zip"
    if best_path.exists():
        report["best"] = json.loads((run_dir / "best.json").read_text())
        _evaluate_all(load_model(best_path), spec, report, "best_")
    atomic_write_text(run_dir / "eval.json", json.dumps(report, indent=1))
    _write_episodes(run_dir / "eval_episodes.csv", results)
    env.close()
    log(
        f"{spec.name}: {report['timesteps']} steps, {wall:.0f} s, eval success "
        f"{summary['success_rate']:.2f} collision {summary['collision_rate']:.2f} out of range "
        f"{summary['out_of_range_rate']:.2f} timeout {summary['timeout_rate']:.2f}"
    )
    return report


@dataclass(frozen=True)
class _Candidate:
    """A checkpoint of a finished run and the evaluation that ranks it."""

    run_dir: Path
    prefix: str  # "" for model.zip, "best_" for best_model.zip
    deterministic: bool
    success_rate: float

    @property
    def zip_path(self) -> Path:
        return self.run_dir / ("best_model.zip" if self.prefix else "model.zip")


def _best_candidate(results: Path, env: str, algo_prefix: str) -> _Candidate:
    """The checkpoint with the highest evaluation success (deterministic or stochastic) among the
    finished ``env`` runs below ``results`` whose configuration starts with ``algo_prefix``; the
    first one found wins a tie (runs in name order, ``model.zip`` before ``best_model.zip``).

    Raises:
        FileNotFoundError: No such run with a model zip.
    """
    best: _Candidate | None = None
    for path in sorted(results.glob(f"{env}_*/eval.json")):
        rep = json.loads(path.read_text())
        spec = json.loads((path.parent / "spec.json").read_text())
        if not spec["config"].startswith(algo_prefix):
            continue
        for prefix in ("", "best_"):
            for det, key in ((True, "eval"), (False, "eval_stochastic")):
                cand = _Candidate(path.parent, prefix, det, -1.0)
                if not cand.zip_path.exists() or prefix + key not in rep:
                    continue
                rate = rep[prefix + key]["success_rate"]
                if rate > (best.success_rate if best else -1.0):
                    best = _Candidate(path.parent, prefix, det, rate)
    if best is None:
        raise FileNotFoundError(
            f"no finished {env} {algo_prefix} run with a model.zip in {results}"
        )
    return best


def ship_best_model(
    results: str | Path,
    dest: str | Path,
    env: str = "complex",
    algo_prefix: str = "ppo",
    check_episodes: int = 20,
) -> dict[str, Any]:
    """Copy the best finished run's model zip to ``dest`` with a JSON card beside it.

    1. Pick the checkpoint (``model.zip`` or ``best_model.zip``) with the highest evaluation
       success, deterministic or stochastic, among ``env`` runs whose configuration starts with
       ``algo_prefix``.
    2. Load it (:func:`load_model`: nothing unpickled) and re-measure it on the first
       ``check_episodes`` evaluation seeds.
    3. Copy it and write the card: the run, its steps, reward mode, the evaluation mode that gave
       the best rate (``deterministic``), its 100-episode success rate and the re-measured rate.

    Raises:
        FileNotFoundError: No finished run with a model zip below ``results``.
        ValueError: The chosen zip holds a pickled entry :func:`load_model` refuses.
    """
    import shutil

    results, dest = Path(results), Path(dest)
    best = _best_candidate(results, env, algo_prefix)
    spec = json.loads((best.run_dir / "spec.json").read_text())
    rep = json.loads((best.run_dir / "eval.json").read_text())
    model = load_model(best.zip_path)
    check, _ = evaluate_model(
        model, env, check_episodes, spec["reward"], deterministic=best.deterministic
    )
    dest.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(dest) as tmp:
        shutil.copyfile(best.zip_path, tmp)
    p = best.prefix
    card = {
        "run": best.run_dir.name,
        "checkpoint": best.zip_path.name,
        "env": env,
        "config": spec["config"],
        "reward": spec["reward"],
        "curriculum": spec["curriculum"],
        "timesteps": int(model.num_timesteps),
        "run_timesteps": rep["timesteps"],
        "train_wall_s": rep["train_wall_s"],
        "deterministic": best.deterministic,
        "success_rate_100": best.success_rate,
        "eval": rep[f"{p}eval"],
        "eval_stochastic": rep.get(f"{p}eval_stochastic"),
        "eval_heldout_layouts": rep.get(f"{p}eval_heldout_layouts"),
        "eval_heldout_layouts_stochastic": rep.get(f"{p}eval_heldout_layouts_stochastic"),
        f"success_rate_{check_episodes}": check["success_rate"],
        "eval_seeds": f"{EVAL_SEED0}..{EVAL_SEED0 + 99}",
        "made_by": f"python -m cso_tutorial nav-ship-model --results {results} --out {dest}",
    }
    atomic_write_text(dest.with_suffix(".json"), json.dumps(card, indent=1))
    return card
