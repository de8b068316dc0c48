"""One evaluation task run: its episode, and what the episode writes (:class:`TaskResult`).

The episode index ``k`` (the task's ``seed``, also the env's and the policy's seed) picks the
start, :func:`~cso_tutorial.exploration.env.start_pose`; the episode ends at the env's coverage
goal (0.98 by default, or the task's), its step budget, or when no reachable frontier is left.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..exploration import make_config, make_policy, run_episode
from ..exploration.env import ExplorationEnv, start_pose
from .results_folder import EPISODE_COLUMNS
from .tasks import Task

#: Coverage curves are stored every this many local steps (and at the last step).
CURVE_STRIDE = 10


class TaskResult(NamedTuple):
    """What one finished task writes.

    Attributes:
        row: Its ``episodes.csv`` row (:data:`~.results_folder.EPISODE_COLUMNS`).
        curve: Its ``curves.csv`` rows (:data:`~.results_folder.CURVE_COLUMNS`), every
            :data:`CURVE_STRIDE` local steps and the last.
        trajectory: ``(T, 2)`` float32 robot positions, metres, one per local step.
        decision_ms: ``(D,)`` float32 planning time of each global decision, ms.
    """

    row: dict
    curve: list[dict]
    trajectory: np.ndarray
    decision_ms: np.ndarray


def run_task(task: Task) -> TaskResult:
    """Run one episode: its ``episodes.csv`` row, curve rows, trajectory and the planning time
    of each decision (see :class:`TaskResult`)."""
    import time

    t0 = time.perf_counter()
    plan = task.floorplan()
    goal = {} if task.coverage_goal is None else {"coverage_goal": task.coverage_goal}
    config = make_config(max_steps=task.max_steps, sensor=task.sensor, **goal)
    env = ExplorationEnv(plan=plan, config=config)
    policy = make_policy(task.policy, seed=task.seed)
    start = start_pose(plan, task.seed, config)
    result = run_episode(env, policy, seed=task.seed, start=start)
    summary = result.summary()
    row = {k: summary.get(k) for k in EPISODE_COLUMNS}
    row.update(
        policy=task.policy,
        scene=task.scene,
        category=task.category,
        seed=task.seed,
        wall_s=round(time.perf_counter() - t0, 2),
        map_path=task.map_path or "",
        map_id=task.map_id,
        max_steps="" if task.max_steps is None else task.max_steps,
        key=task.key,
        sensor=task.sensor,
        start_x=round(start[0], 4),
        start_y=round(start[1], 4),
        start_yaw=round(start[2], 4),
    )
    traj = np.asarray(env.trajectory, dtype=np.float32)
    return TaskResult(
        row, _curve_rows(task, result), traj, np.asarray(result.decision_ms, dtype=np.float32)
    )


def _curve_rows(task: Task, result) -> list[dict]:
    """The ``curves.csv`` rows (:data:`~.results_folder.CURVE_COLUMNS`) of ``task``'s episode
    ``result``: every :data:`CURVE_STRIDE` local steps and the last."""
    keep = np.unique(np.r_[np.arange(0, len(result.step), CURVE_STRIDE), len(result.step) - 1])
    return [
        dict(
            policy=task.policy,
            scene=task.scene,
            category=task.category,
            seed=task.seed,
            step=int(result.step[k]),
            coverage=round(float(result.coverage[k]), 5),
            path_m=round(float(result.path_m[k]), 3),
            key=task.key,
        )
        for k in keep
    ]
