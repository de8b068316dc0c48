"""Run every policy on every scene, in worker processes, resumably.

A *task* is one episode: (policy, scene, map, step budget, episode index). Tasks run on a
:class:`~cso_tutorial.parallel.Executor` (one torch thread per worker): a pool of spawned
processes, or Ray actors with ``backend="ray"``, with the same results; each finished task, as
it arrives, appends one row to ``episodes.csv``, its coverage curve to ``curves.csv``, its
trajectory to ``trajectories/<key>.npy`` and the planning time of each decision to
``decisions/<key>.npy``.
A re-run with the same ``--out`` skips the tasks whose rows are already there, so an interrupted
evaluation resumes where it stopped.

The task key (:func:`task_key`, the ``key`` column) names everything an episode depends on::

    <policy>__<scene>__<map id>__steps-<budget>__<seed>
    greedy-dist__small-300__generated__steps-default__0
    random__office__sha-3fa2c1d09e8b__steps-60__0

``<map id>`` is ``generated`` for a generated scene (its name ``<category>-<seed>`` fixes it)
and ``sha-`` plus 12 hex digits of the SHA-256 of a map file's loaded content (grid, resolution,
origin, start, circles; :func:`map_id`), so two maps with the same file name in different
folders never share rows or files, and an edited map runs again. ``<budget>`` is ``--max-steps``,
or ``default`` for the env's budget by size category. Result folders of the older layout
(rows keyed ``<policy>__<scene>__<seed>`` only, no ``key`` column) can still be read by
:mod:`~cso_tutorial.evaluation.report`, but not resumed into: :func:`run_tasks` refuses them
with a clear error.

Start poses: the episode index ``k`` (the ``seed`` column, also the env's and the policy's seed)
picks the start, :func:`~cso_tutorial.exploration.env.start_pose`: ``k = 0`` is the plan's
start, ``k >= 1`` a seeded random traversable pose that depends on the scene and ``k`` only, so
``--episodes 3`` runs every scene from 3 start poses and every policy's episode ``k`` starts from
the same pose (paired differences).

Coverage goal: an episode ends when its coverage reaches the env's goal (0.98 by default), so
"final coverage" is where the last scan took it past that goal. ``coverage_goal=1.0`` (``evaluate
--coverage-goal 1``) runs every episode to its step budget or until no reachable frontier is
left: the coverage *at the step budget*. A goal other than the default is part of the key
(``...__steps-<budget>__goal-<g>__<seed>``; default keys are unchanged), and one results folder
holds one goal (:func:`run_tasks` refuses to mix them).

Settings that cannot mix: besides the key, ``settings.json`` records what else an episode depends
on (:func:`run_settings`): the step budget, the regime, the coverage goal, the package version,
the content id of every scene's map and a hash of every learned policy's checkpoint
(:func:`policy_fingerprint`). A resume whose settings differ from the folder's is refused before
any episode runs, naming the setting and both values (:func:`check_settings`): another
``--max-steps``, a map edited under the same name or a retrained checkpoint under the same
policy name would otherwise average old and new episodes into one table. Folders written before
``settings.json`` existed are checked against what their rows record.

One writer: :func:`run_tasks` holds the folder (:func:`~cso_tutorial.files.folder_lock`), so a
second run into the same folder is refused at once instead of losing rows.

Regimes: every task of a run has one regime (``sensor``: ``lidar``, the CSO paper's real robot,
or ``depth``, our stand-in for its simulated experiments; see
:data:`~cso_tutorial.exploration.env.REGIMES`). It is a column of ``episodes.csv``, not part of
the key: one results folder holds one regime, and :func:`run_tasks` refuses to resume a folder
written in the other one.

This module runs the tasks (:func:`run_tasks`, on the executor) and gathers the public names of
the evaluation's runner; the rest lives in one module per idea:

* :mod:`~cso_tutorial.evaluation.task_keys`: :func:`task_key`, :func:`key_goal`,
  :func:`map_id`, ``GENERATED_MAP_ID``, :func:`check_coverage_goal`.
* :mod:`~cso_tutorial.evaluation.tasks`: :class:`Task`, :func:`make_tasks`.
* :mod:`~cso_tutorial.evaluation.episode`: :func:`run_task`, :class:`TaskResult`,
  ``CURVE_STRIDE``.
* :mod:`~cso_tutorial.evaluation.results_folder`: ``EPISODE_COLUMNS``, ``CURVE_COLUMNS``,
  :func:`check_results_folder`, :func:`check_folder_sensor`, :func:`done_keys`.
* :mod:`~cso_tutorial.evaluation.folder_settings`: ``settings.json``: :func:`run_settings`,
  :func:`policy_fingerprint`, :func:`recorded_settings`, :func:`check_settings`,
  :func:`write_settings`.
* :mod:`~cso_tutorial.evaluation.results_append`: each result's files appended
  (:func:`~cso_tutorial.evaluation.results_append.save_result`), :func:`drop_policies`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..files import folder_lock
from ..parallel import Executor, check_backend
from .episode import CURVE_STRIDE, TaskResult, run_task
from .folder_settings import (
    FOLDER_SETTINGS,
    SETTINGS_FILE,
    check_settings,
    policy_fingerprint,
    recorded_settings,
    run_settings,
    write_settings,
)
from .results_append import drop_policies, drop_unfinished_curves, save_result
from .results_folder import (
    CURVE_COLUMNS,
    EPISODE_COLUMNS,
    check_folder_goal,
    check_folder_sensor,
    check_results_folder,
    done_keys,
    folder_sensors,
)
from .task_keys import GENERATED_MAP_ID, check_coverage_goal, key_goal, map_id, task_key
from .tasks import Task, check_count, make_tasks

__all__ = [
    "CURVE_COLUMNS",
    "CURVE_STRIDE",
    "EPISODE_COLUMNS",
    "FOLDER_SETTINGS",
    "GENERATED_MAP_ID",
    "SETTINGS_FILE",
    "Task",
    "TaskResult",
    "check_coverage_goal",
    "check_folder_sensor",
    "check_results_folder",
    "check_settings",
    "done_keys",
    "drop_policies",
    "folder_sensors",
    "key_goal",
    "make_tasks",
    "map_id",
    "policy_fingerprint",
    "recorded_settings",
    "run_settings",
    "run_task",
    "run_tasks",
    "task_key",
    "write_settings",
]


def _worker_init(registrations: dict | None = None) -> None:
    """Per worker: one torch thread, and the policies registered in the parent (a spawned
    worker imports a fresh registry)."""
    import torch

    from ..exploration.policies import register_policy

    torch.set_num_threads(1)
    for name, factory in (registrations or {}).items():
        register_policy(name, factory)


def run_tasks(
    tasks: Sequence[Task],
    out: Path,
    workers: int = 1,
    progress: bool = True,
    settings: dict | None = None,
    backend: str = "process",
    address: str | None = None,
) -> int:
    """Run the tasks not yet done in ``out`` and append their results; returns how many ran.

    Args:
        tasks: From :func:`make_tasks`.
        out: The results folder (created if needed).
        workers: Episodes at once, an int >= 1 (capped at the tasks to run, and at this
            machine's CPUs unless they run on a Ray cluster at ``address``).
        progress: Show a progress bar.
        settings: The tasks' :func:`run_settings`, when the caller has them already.
        backend: Where the episodes run, ``"process"`` (a pool of spawned processes) or
            ``"ray"`` (:class:`~cso_tutorial.parallel.Executor`); the results are the same.
        address: The ray backend's cluster, or None for a local Ray instance.

    Raises:
        ValueError: ``workers`` is not an int >= 1, an unknown or uninstalled ``backend``,
            ``out`` holds results of another layout (:func:`check_results_folder`), of another
            regime (:func:`check_folder_sensor`), of another coverage goal
            (:func:`~cso_tutorial.evaluation.results_folder.check_folder_goal`) or of other
            settings (:func:`check_settings`), the tasks mix regimes, or another run is writing
            into ``out``; all before any work.
    """
    check_count("workers", workers)
    check_backend(backend)
    out = Path(out)
    check_results_folder(out)
    for sensor in sorted({t.sensor for t in tasks}):
        check_folder_sensor(out, sensor)
    if len({t.sensor for t in tasks}) > 1:
        raise ValueError("run_tasks: the tasks mix regimes; one results folder holds one regime")
    goals = {t.coverage_goal for t in tasks}
    if len(goals) > 1:
        raise ValueError("run_tasks: the tasks mix coverage goals; one folder holds one goal")
    check_folder_goal(out, goals)
    settings = settings or run_settings(tasks)
    check_settings(out, settings)
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out, "evaluate"):
        return _run_new_tasks(tasks, out, progress, settings, workers, backend, address)


def _executor(workers: int, tasks: Sequence[Task], backend: str, address: str | None) -> Executor:
    """The executor of ``tasks``: ``workers`` spawned processes or Ray actors, each with one
    torch thread and the policies registered in this process (:func:`_worker_init`); at most
    one per task, and one per CPU of this machine unless they run on a Ray cluster."""
    from ..exploration.policies import POLICIES

    cap = len(tasks) if address is not None else min(len(tasks), os.cpu_count() or 1)
    registrations = {t.policy: POLICIES[t.policy] for t in tasks}
    return Executor(
        backend=backend,
        workers=max(1, min(workers, cap)),
        initializer=_worker_init,
        initargs=(registrations,),
        start_method="spawn",
        address=address,
    )


def _run_new_tasks(
    tasks: Sequence[Task],
    out: Path,
    progress: bool,
    settings: dict,
    workers: int,
    backend: str,
    address: str | None,
) -> int:
    """:func:`run_tasks` once it holds the folder: the tasks not done yet, run and recorded."""
    done = done_keys(out)
    if tasks:
        write_settings(out, settings)
    (out / "trajectories").mkdir(exist_ok=True)
    (out / "decisions").mkdir(exist_ok=True)
    drop_unfinished_curves(out, done)
    todo = [t for t in tasks if t.key not in done]
    if not todo:
        return 0
    # Long scenes first, so that the pool does not end waiting on one super-large episode.
    order = {"super-large": 0, "large": 1, "middle": 2, "small": 3}
    todo.sort(key=lambda t: order.get(t.category, 4))
    from tqdm.auto import tqdm

    bar = tqdm(total=len(todo), desc="evaluate", unit="episode", disable=not progress)
    executor = _executor(workers, todo, backend, address)

    def record(result: TaskResult) -> None:
        row = result.row
        save_result(out, result)
        bar.set_postfix_str(f"{row['policy']} {row['scene']} {row['final_coverage']:.2f}")
        bar.update()

    for result in executor.imap_unordered(run_task, todo):
        record(result)
    bar.close()
    return len(todo)
