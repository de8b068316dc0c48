"""Training one study run (:func:`train_run`): start or resume, learn with the study's
callbacks (curve, checkpoints, curriculum, best-checkpoint validation), then evaluate."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

from ..files import atomic_write_text
from .policy import NORMALISATION_SUFFIX, load_policy
from .run_envs import make_vec_env
from .run_eval import evaluate_all, select_on_validation, validate_model, write_episodes
from .run_model import (
    REPLAY_FILE,
    build_model,
    resume_model,
    run_policy,
    save_checkpoint,
    save_run_policy,
)
from .run_spec import CURRICULUM, SUCCESS_DOWN, SUCCESS_UP, SUCCESS_WINDOW, RunSpec
from .run_warmstart import warm_start

#: Files of a run that a fresh (not resumed) start deletes.
STALE_FILES = (
    "curve.csv",
    "state.json",
    "eval.json",
    "best.json",
    "best_model.zip",
    "selection.csv",
    "curriculum.csv",
    "bc.json",
    REPLAY_FILE,
    "model.policy.json",
    "model" + NORMALISATION_SUFFIX,
    "best_model.policy.json",
    "best_model" + NORMALISATION_SUFFIX,
)


@dataclass
class _Progress:
    """Where a run stands: steps done, training wall time (seconds), episodes finished, the
    success-rate curriculum's level."""

    timesteps: int = 0
    wall_s: float = 0.0
    episodes: int = 0
    curriculum_level: int = 0


def _start_or_resume(spec: RunSpec, run_dir: Path, env, resume: bool, log) -> tuple[Any, _Progress]:
    """Step 1 of :func:`train_run`: the model to train, from the checkpoint or fresh.

    Resuming needs ``state.json`` and ``model.zip``; it restores the normalisation statistics,
    SAC's replay buffer and the shaping's annealing clock too. A fresh start deletes the run's
    :data:`STALE_FILES` first, then runs the behaviour-cloning warm start if asked.
    """
    state_path = run_dir / "state.json"
    if resume and state_path.exists() and (run_dir / "model.zip").exists():
        state = json.loads(state_path.read_text())
        progress = _Progress(
            state["timesteps"], state["wall_s"], state["episodes"], state.get("curriculum_level", 0)
        )
        model = resume_model(spec, run_dir, env, progress.timesteps)
        log(f"{spec.name}: resuming at {progress.timesteps} steps ({progress.wall_s:.0f} s so far)")
        return model, progress
    if resume:
        log(f"{spec.name}: no checkpoint in {run_dir}, starting fresh")
    for stale in STALE_FILES:
        (run_dir / stale).unlink(missing_ok=True)
    model = build_model(spec, env)
    if spec.bc_episodes > 0:
        bc = warm_start(model, spec, env)
        atomic_write_text(run_dir / "bc.json", json.dumps(bc, indent=1))
        log(f"{spec.name}: behaviour cloning MSE {bc['mse_before']:.4f} -> {bc['mse_after']:.4f}")
    return model, _Progress()


def _learn(model, spec: RunSpec, run_dir: Path, progress: _Progress, progress_bar: bool) -> float:
    """Step 2 of :func:`train_run`: train the remaining steps with the study's callbacks.

    Returns:
        The run's training wall time in seconds (all sessions), as checkpointed.
    """
    from .callbacks import BestCheckpoint, Checkpointer, CurveLogger, UpdateThreads

    env = model.get_env()
    curve = CurveLogger(
        run_dir / "curve.csv",
        spec.log_every,
        wall_offset=progress.wall_s,
        episodes=progress.episodes,
    )
    curriculum, state = _curriculum(spec, run_dir, progress, env)
    save = partial(save_checkpoint, spec=spec, venv=env)
    ckpt = Checkpointer(run_dir, spec.checkpoint_every, curve, save=save, state=state)
    callbacks: list = [curve, ckpt, *curriculum]
    if spec.update_threads > 1:
        callbacks.append(UpdateThreads(spec.update_threads))
    if spec.select_every > 0:
        validate = partial(validate_model, spec=spec)
        keep = partial(save_run_policy, spec=spec, venv=env)
        callbacks.append(BestCheckpoint(run_dir, spec.select_every, validate, save=keep))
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


def _curriculum(spec: RunSpec, run_dir: Path, progress: _Progress, env) -> tuple[list, Any]:
    """The curriculum callback of the run (none, by steps or by success rate) and the
    ``state()`` of its counters for the checkpoint (or None). The training envs get the goal
    distance it starts with before training starts, so their first episodes have it too."""
    from .callbacks import (
        GoalCurriculum,
        SuccessCurriculum,
        SuccessRateCurriculum,
        set_goal_distance,
    )

    if spec.curriculum is True:
        by_steps = GoalCurriculum(spec.timesteps, CURRICULUM)
        set_goal_distance(env, by_steps.goal_distance_at(progress.timesteps))
        return [by_steps], None
    if spec.curriculum != "success":
        return [], None
    levels = [dist for _, dist in CURRICULUM]
    rule = SuccessCurriculum(
        levels, SUCCESS_UP, SUCCESS_DOWN, SUCCESS_WINDOW, progress.curriculum_level
    )
    set_goal_distance(env, rule.goal_distance)
    callback = SuccessRateCurriculum(rule, run_dir / "curriculum.csv", progress.episodes)
    return [callback], lambda: {"curriculum_level": rule.level}


def train_run(
    spec: RunSpec, out: str | Path, resume: bool = False, progress_bar: bool = False, log=print
) -> dict[str, Any]:
    """Train (or resume) one run into ``out/<spec.name>/`` and evaluate it.

    1. Load the checkpoint (``resume=True``) or build a fresh model (and warm-start it).
    2. Train the remaining steps, logging the curve and checkpointing.
    3. Evaluate the final model and, if kept, the best validated one
       (:func:`~.run_eval.evaluate_all`), both through their observation pipeline on raw env
       observations.

    Files written: ``spec.json``, ``curve.csv``, ``model.zip`` with its card
    ``model.policy.json`` (and ``model.vecnormalize.json`` with ``normalize``), ``state.json``
    (checkpoint counters), ``eval.json`` (summary on the training layouts, or the test split,
    and, for the complex env, on 16 held-out layouts) and ``eval_episodes.csv``; with
    ``select_every`` also ``best_model.zip`` (and its card), ``best.json``, ``selection.csv`` and
    ``best_eval_episodes.csv``; ``eval.json``'s ``selection`` is the checkpoint chosen on
    ``select_episodes`` validation episodes (:func:`~.run_eval.select_on_validation`); with
    ``bc_episodes`` ``bc.json``; with ``curriculum="success"`` ``curriculum.csv``; for SAC
    ``replay_buffer.npz``.

    Returns:
        The ``eval.json`` content (with ``timesteps`` and ``train_wall_s``).
    """
    import torch

    torch.set_num_threads(1)  # small MLPs: one thread is fastest, and runs can share a machine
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
    if spec.layouts == "procedural":
        report["eval_layouts"] = "test split"
    final_policy = run_policy(model, spec, env)
    summary, results = evaluate_all(final_policy, spec, report, "")
    best_path = run_dir / "best_model.zip"
    candidates = {"model.zip": final_policy}
    if best_path.exists():
        report["best"] = json.loads((run_dir / "best.json").read_text())
        best_policy = load_policy(best_path)
        _, best_results = evaluate_all(best_policy, spec, report, "best_")
        write_episodes(run_dir / "best_eval_episodes.csv", best_results)
        candidates["best_model.zip"] = best_policy
    report["selection"] = select_on_validation(candidates, spec)
    atomic_write_text(run_dir / "eval.json", json.dumps(report, indent=1))
    write_episodes(run_dir / "eval_episodes.csv", results)
    env.close()
    log(
        f"{spec.name}: {report['timesteps']} steps, {wall:.0f} s, eval success "
        f"{summary['success_rate']:.2f} collision {summary['collision_rate']:.2f} out of range "
        f"{summary['out_of_range_rate']:.2f} timeout {summary['timeout_rate']:.2f}"
    )
    return report
