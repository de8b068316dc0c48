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
:mod:`.report`, but not resumed into: :func:`run_tasks` refuses them with a clear error.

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
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cso_tutorial import __version__

from ..exploration import make_config, make_policy, run_episode
from ..exploration.config import DEFAULT_SENSOR, check_sensor
from ..exploration.env import ExplorationEnv, start_pose
from ..exploration.policies import check_policy_name
from ..files import atomic_open, atomic_write_text, folder_lock
from ..parallel import Executor, check_backend
from ..world.floorplan import FloorPlan
from ..world.generate import generate_floorplan
from ..world.mapio import load_map

#: Columns of ``episodes.csv``: the eight headline metrics first, then the task's identity, then
#: (appended later, so the older columns keep their places) steps and path to 99 %, the coverage
#: at 25 / 50 / 75 / 100 % of the step budget, the area under the coverage curve over the budget
#: (:mod:`cso_tutorial.exploration.metrics`), the decisions to 90 %, the regime (``sensor``) and
#: the start pose (metres, radians).
EPISODE_COLUMNS = (
    "policy",
    "scene",
    "category",
    "seed",
    "final_coverage",
    "steps_to_90",
    "path_to_90_m",
    "mean_planning_ms",
    "p95_planning_ms",
    "steps_to_95",
    "path_to_95_m",
    "steps",
    "path_m",
    "explored_m2",
    "decisions",
    "termination",
    "wall_s",
    "map_path",
    "map_id",
    "max_steps",
    "key",
    "steps_to_99",
    "path_to_99_m",
    "coverage_at_25",
    "coverage_at_50",
    "coverage_at_75",
    "coverage_at_100",
    "coverage_auc",
    "decisions_to_90",
    "sensor",
    "start_x",
    "start_y",
    "start_yaw",
)
CURVE_COLUMNS = ("policy", "scene", "category", "seed", "step", "coverage", "path_m", "key")
#: Coverage curves are stored every this many local steps (and at the last step).
CURVE_STRIDE = 10
#: Map id of a generated scene (its name fixes the plan).
GENERATED_MAP_ID = "generated"


def map_id(plan: FloorPlan) -> str:
    """A stable id of a loaded map: ``sha-`` and 12 hex digits of the SHA-256 of its content
    (grid shape and cells, resolution, origin, start, circles); the file's name and folder do
    not enter it."""
    h = hashlib.sha256()
    h.update(repr((plan.grid.shape, plan.resolution, plan.origin, plan.start)).encode())
    h.update(np.ascontiguousarray(plan.grid, dtype=np.int8).tobytes())
    h.update(np.ascontiguousarray(plan.circles, dtype=np.float64).tobytes())
    return f"sha-{h.hexdigest()[:12]}"


def task_key(
    policy: str,
    scene: str,
    map_id: str,
    max_steps: int | None,
    seed: int,
    coverage_goal: float | None = None,
) -> str:
    """``<policy>__<scene>__<map id>__steps-<budget>__<seed>``; the budget is ``max_steps``
    (local steps) or ``default`` when None (the env's budget by size category)."""
    budget = "default" if max_steps is None else str(int(max_steps))
    goal = "" if coverage_goal is None else f"goal-{float(coverage_goal):g}__"
    return f"{policy}__{scene}__{map_id}__steps-{budget}__{goal}{seed}"


def key_goal(key: str) -> float | None:
    """The coverage goal a task key names (None: the env's default)."""
    for part in key.split("__"):
        if part.startswith("goal-"):
            return float(part[len("goal-") :])
    return None


def _goal_name(goal: float | None) -> str:
    return "the default" if goal is None else f"{goal:g}"


def check_coverage_goal(goal) -> float | None:
    """``goal`` as a float in (0, 1], or None.

    Raises:
        ValueError: not None and not a number in (0, 1].
    """
    if goal is None:
        return None
    if isinstance(goal, bool) or not isinstance(goal, int | float) or not 0.0 < goal <= 1.0:
        raise ValueError(f"coverage_goal must be None or a number in (0, 1], got {goal!r}")
    return float(goal)


@dataclass(frozen=True)
class Task:
    """One episode to run.

    Attributes:
        policy: Registered policy name.
        scene: Scene name (``<category>-<seed>`` or the map file's stem).
        category: Size category of the scene's traversable area.
        seed: Episode seed (env reset and policy).
        map_path: A map file to load, or None for a generated scene.
        plan_category: Generator category of a generated scene.
        plan_seed: Generator seed of a generated scene.
        max_steps: Local-step budget, or None for the env's default by category.
        map_id: :data:`GENERATED_MAP_ID`, or a map file's :func:`map_id`.
        sensor: The regime, a key of :data:`~cso_tutorial.exploration.env.REGIMES`.
        coverage_goal: The coverage that ends the episode, or None for the env's default.
    """

    policy: str
    scene: str
    category: str
    seed: int
    map_path: str | None = None
    plan_category: str | None = None
    plan_seed: int | None = None
    max_steps: int | None = None
    map_id: str = GENERATED_MAP_ID
    sensor: str = DEFAULT_SENSOR
    coverage_goal: float | None = None

    @property
    def key(self) -> str:
        """The resume key and the stem of the task's files (:func:`task_key`)."""
        return task_key(
            self.policy, self.scene, self.map_id, self.max_steps, self.seed, self.coverage_goal
        )

    def floorplan(self) -> FloorPlan:
        if self.map_path is not None:
            return load_map(self.map_path)
        return generate_floorplan(self.plan_category, self.plan_seed)


def make_tasks(
    policies: Sequence[str],
    scenes: Iterable,
    maps: Sequence[str | Path] = (),
    episodes: int = 1,
    max_steps: int | None = None,
    sensor: str = DEFAULT_SENSOR,
    coverage_goal: float | None = None,
) -> list[Task]:
    """All (policy, scene, episode) tasks; validates names and maps first.

    Args:
        policies: Registered policy names.
        scenes: Split scenes (objects with ``category``, ``seed``, ``name``).
        maps: Extra map files (anything :func:`load_map` reads).
        episodes: Start poses per policy and scene, an int >= 1: episode indices (and seeds)
            0 .. episodes - 1, episode 0 from the plan's start, the others from seeded random
            starts (:func:`~cso_tutorial.exploration.env.start_pose`).
        max_steps: Local-step budget per episode, an int >= 1 (None: the env's default by
            regime and category).
        sensor: The regime, ``"lidar"`` or ``"depth"``.
        coverage_goal: The coverage that ends an episode, in (0, 1] (None: the env's 0.98).

    Returns:
        The tasks, each key once (a map given twice, or two files with the same name and
        content, run once).

    Raises:
        ValueError: unknown policy or regime, bad map, episodes or max_steps not an int >= 1.
        FileNotFoundError: a map file does not exist.
    """
    check_sensor(sensor)
    coverage_goal = check_coverage_goal(coverage_goal)
    _check_count("episodes", episodes)
    if max_steps is not None:
        _check_count("max_steps", max_steps)
    if not policies:
        raise ValueError("no policies given")
    for name in policies:
        check_policy_name(name)
    places: list[dict] = []
    for scene in scenes:
        places.append(
            dict(
                scene=scene.name,
                category=scene.category,
                plan_category=scene.category,
                plan_seed=scene.seed,
            )
        )
    for path in maps:
        plan = load_map(path)  # fails clearly on a bad file, before any work
        places.append(
            dict(
                scene=plan.name,
                category=plan.size_category,
                map_path=str(path),
                map_id=map_id(plan),
            )
        )
    if not places:
        raise ValueError("no scenes: give a split and/or --maps")
    tasks = [
        Task(
            policy=p,
            seed=e,
            max_steps=max_steps,
            sensor=sensor,
            coverage_goal=coverage_goal,
            **place,
        )
        for place in places
        for p in policies
        for e in range(episodes)
    ]
    unique: dict[str, Task] = {}
    for task in tasks:
        unique.setdefault(task.key, task)
    return list(unique.values())


def _check_count(name: str, value) -> int:
    """``value`` if it is an int >= 1 (not a bool), else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


class TaskResult(NamedTuple):
    """What one finished task writes.

    Attributes:
        row: Its ``episodes.csv`` row (:data:`EPISODE_COLUMNS`).
        curve: Its ``curves.csv`` rows (:data:`CURVE_COLUMNS`), every :data:`CURVE_STRIDE`
            local steps and the last.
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
    keep = np.unique(np.r_[np.arange(0, len(result.step), CURVE_STRIDE), len(result.step) - 1])
    curve = [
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
    traj = np.asarray(env.trajectory, dtype=np.float32)
    return TaskResult(row, curve, traj, np.asarray(result.decision_ms, dtype=np.float32))


def _worker_init(registrations: dict | None = None) -> None:
    """Per worker: one torch thread, and the policies registered in the parent (a spawned
    worker imports a fresh registry)."""
    import torch

    from ..exploration.policies import register_policy

    torch.set_num_threads(1)
    for name, factory in (registrations or {}).items():
        register_policy(name, factory)


def _csv_header(path: Path) -> list[str] | None:
    """The header of a CSV file, or None if the file is absent or empty."""
    if not path.exists() or path.stat().st_size == 0:
        return None
    with path.open(newline="") as f:
        return next(csv.reader(f), None)


def check_results_folder(out: Path) -> None:
    """Make sure ``out``'s ``episodes.csv`` and ``curves.csv`` (where present) have this
    version's columns, so that resuming into ``out`` appends to matching tables.

    Raises:
        ValueError: a header differs, e.g. a folder of the older layout (without the ``key``,
            ``map_id`` and ``max_steps`` columns); the message names the file.
    """
    for name, columns in (("episodes.csv", EPISODE_COLUMNS), ("curves.csv", CURVE_COLUMNS)):
        path = Path(out) / name
        header = _csv_header(path)
        if header is not None and header != list(columns):
            raise ValueError(
                f"{path} has the columns {','.join(header)}, not this version's "
                f"{','.join(columns)}: it was written by an older evaluate (results keyed by "
                "policy, scene and seed only); evaluate into a new --out folder, or move the "
                "old results away first"
            )


def folder_sensors(out: Path) -> set[str]:
    """The regimes of the rows in ``out/episodes.csv`` (empty when there are none)."""
    path = Path(out) / "episodes.csv"
    if _csv_header(path) is None:
        return set()
    check_results_folder(out)
    with path.open(newline="") as f:
        return {r["sensor"] for r in csv.DictReader(f)}


def check_folder_sensor(out: Path, sensor: str) -> None:
    """Refuse to resume into ``out`` when its ``episodes.csv`` holds another regime's rows.

    Raises:
        ValueError: naming the folder, its regime and the one asked for.
    """
    other = folder_sensors(out) - {sensor}
    if other:
        raise ValueError(
            f"{Path(out) / 'episodes.csv'} holds episodes of the {', '.join(sorted(other))} "
            f"regime, not {sensor!r}: one results folder holds one regime; evaluate into "
            "another --out folder"
        )


#: The file of a results folder that records the settings its episodes were run with.
SETTINGS_FILE = "settings.json"
#: Settings one results folder holds a single value of (:func:`run_settings`).
FOLDER_SETTINGS = ("max_steps", "sensor", "coverage_goal", "version")


def policy_fingerprint(name: str) -> str:
    """What a policy's episodes depend on beyond its name: ``built-in`` for a policy without a
    checkpoint, else ``sha-`` and 12 hex digits of the SHA-256 of its checkpoint's
    ``config.json`` and weight files (``*.pt`` but the optimiser's ``train_state.pt``).

    The policy is made once here, so a checkpoint that does not load fails now, before any
    episode runs.
    """
    folder = getattr(make_policy(name, seed=0), "checkpoint", None)
    if folder is None:
        return "built-in"
    h = hashlib.sha256()
    files = [Path(folder) / "config.json", *sorted(Path(folder).glob("*.pt"))]
    for path in files:
        if path.name != "train_state.pt" and path.is_file():
            h.update(path.name.encode() + b"\0" + path.read_bytes())
    return f"sha-{h.hexdigest()[:12]}"


def run_settings(tasks: Sequence[Task], fingerprints: dict[str, str] | None = None) -> dict:
    """The settings ``tasks`` run with: one value each of :data:`FOLDER_SETTINGS`, the map id
    of every map file (by its path as given) or generated scene (by name), and the fingerprint
    of every policy (:func:`policy_fingerprint`, computed here unless given).

    Raises:
        ValueError: the tasks mix budgets.
    """
    budgets = {t.max_steps for t in tasks}
    if len(budgets) > 1:
        raise ValueError("run_tasks: the tasks mix step budgets; one folder holds one budget")
    policies = sorted({t.policy for t in tasks})
    given = fingerprints or {}
    return {
        "max_steps": next(iter(budgets), None),
        "sensor": tasks[0].sensor if tasks else None,
        "coverage_goal": tasks[0].coverage_goal if tasks else None,
        "version": __version__,
        "maps": {t.map_path or t.scene: t.map_id for t in tasks},
        "policies": {p: given.get(p) or policy_fingerprint(p) for p in policies},
    }


def recorded_settings(out: Path) -> dict | None:
    """The settings of the episodes already in ``out``: its ``settings.json``, or for a folder
    written before that file existed, what its rows record (budget, regime, goal, map ids; no
    version or policy fingerprints). None when the folder holds no episode.

    Raises:
        ValueError: ``settings.json`` is unreadable or malformed, naming the file and field.
    """
    path = Path(out) / SETTINGS_FILE
    if path.is_file():
        return _read_settings(path)
    if _csv_header(Path(out) / "episodes.csv") is None:
        return None
    check_results_folder(out)
    with (Path(out) / "episodes.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    held: dict = {"maps": {}, "policies": {}}
    budgets = {int(r["max_steps"]) if r["max_steps"] else None for r in rows}
    goals = {key_goal(r["key"]) for r in rows}
    for field, values in (("max_steps", budgets), ("sensor", {r["sensor"] for r in rows})):
        held[field] = next(iter(values)) if len(values) == 1 else sorted(values, key=str)
    held["coverage_goal"] = next(iter(goals)) if len(goals) == 1 else sorted(goals, key=str)
    for r in rows:
        held["maps"].setdefault(r["map_path"] or r["scene"], r["map_id"])
    return held


def _read_settings(path: Path) -> dict:
    try:
        held = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not readable JSON ({err})") from None
    if not isinstance(held, dict):
        raise ValueError(f"{path}: must hold a JSON object, not {type(held).__name__}")
    for field in ("maps", "policies"):
        if not isinstance(held.get(field), dict):
            raise ValueError(f"{path}: field {field!r} must be an object of names to ids")
    return held


def check_settings(out: Path, settings: dict, ignore_policies: Sequence[str] = ()) -> None:
    """Refuse to add episodes run with ``settings`` to ``out`` when its episodes were run with
    other ones (:func:`recorded_settings`); the policies in ``ignore_policies`` are about to be
    dropped (``--replace``) and are not compared.

    Raises:
        ValueError: naming the folder, the setting and both values.
    """
    held = recorded_settings(out)
    if held is None:
        return
    for field in FOLDER_SETTINGS:
        if field in held and held[field] != settings[field]:
            _refuse(out, field, held[field], settings[field])
    for group, what in (("maps", "the map id of"), ("policies", "the checkpoint of policy")):
        for name, value in settings[group].items():
            old = held[group].get(name)
            if old is not None and old != value and name not in ignore_policies:
                _refuse(out, f"{what} {name!r}", old, value)


def _refuse(out: Path, setting: str, held, asked) -> None:
    raise ValueError(
        f"{Path(out)}: its episodes were run with {setting} = {_shown(held)}, this run has "
        f"{_shown(asked)}: one results folder holds one setting; evaluate into another --out "
        "folder (or --replace the policy whose checkpoint changed)"
    )


def _shown(value) -> str:
    return "the default" if value is None else json.dumps(value)


def write_settings(out: Path, settings: dict, drop_policies: Sequence[str] = ()) -> Path:
    """Record ``settings`` in ``out/settings.json``, merged with what it held (the maps and
    policies of earlier runs stay, but those in ``drop_policies``)."""
    held = recorded_settings(out) or {"maps": {}, "policies": {}}
    merged = {**held, **{f: settings[f] for f in FOLDER_SETTINGS}}
    merged["maps"] = {**held["maps"], **settings["maps"]}
    policies = {p: v for p, v in held["policies"].items() if p not in drop_policies}
    merged["policies"] = {**policies, **settings["policies"]}
    text = json.dumps(merged, indent=1, sort_keys=True) + "\n"
    return atomic_write_text(Path(out) / SETTINGS_FILE, text)


def done_keys(out: Path) -> set[str]:
    """Keys of the tasks already in ``out/episodes.csv`` (:func:`task_key`, its ``key`` column).

    Raises:
        ValueError: ``episodes.csv`` is not of this version (:func:`check_results_folder`).
    """
    path = Path(out) / "episodes.csv"
    if _csv_header(path) is None:
        return set()
    check_results_folder(out)
    with path.open(newline="") as f:
        return {r["key"] for r in csv.DictReader(f)}


def _csv_text(columns: Sequence[str], rows: list[dict], header: bool) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns))
    if header:
        writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _append(path: Path, columns: Sequence[str], rows: list[dict]) -> None:
    """Append ``rows`` to the CSV ``path`` (header first if new), atomically: the old content
    and the new rows replace the file in one step."""
    old = path.read_bytes() if path.exists() else b""
    text = _csv_text(columns, rows, header=not old)
    with atomic_open(path, "wb") as f:
        f.write(old)
        f.write(text.encode("utf-8"))


def _drop_unfinished_curves(out: Path, done: set[str]) -> None:
    """Remove the ``curves.csv`` rows of tasks without an ``episodes.csv`` row (a run stopped
    between the two appends), so that their re-run does not add the curve twice."""
    path = out / "curves.csv"
    if _csv_header(path) is None:
        return
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    keep = [r for r in rows if r["key"] in done]
    if len(keep) < len(rows):
        with atomic_open(path, "w", newline="", encoding="utf-8") as f:
            f.write(_csv_text(CURVE_COLUMNS, keep, header=True))


def drop_policies(out: Path, policies: Sequence[str]) -> int:
    """Remove every episode of ``policies`` from the results folder ``out`` (its rows in
    ``episodes.csv`` and ``curves.csv``, its trajectory, decision and GIF files), so that a
    retrained checkpoint under the same name runs again; returns the episodes removed.
    ``episodes.csv`` is rewritten first: a stop half-way leaves orphan files, never a row
    without its curve."""
    out = Path(out)
    path = out / "episodes.csv"
    if _csv_header(path) is None:
        return 0
    check_results_folder(out)
    drop = set(policies)
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    gone = [r for r in rows if r["policy"] in drop]
    if not gone:
        return 0
    with atomic_open(path, "w", newline="", encoding="utf-8") as f:
        f.write(_csv_text(EPISODE_COLUMNS, [r for r in rows if r["policy"] not in drop], True))
    _drop_unfinished_curves(out, {r["key"] for r in rows if r["policy"] not in drop})
    if (out / SETTINGS_FILE).is_file():
        held = _read_settings(out / SETTINGS_FILE)
        held["policies"] = {p: v for p, v in held["policies"].items() if p not in drop}
        atomic_write_text(out / SETTINGS_FILE, json.dumps(held, indent=1, sort_keys=True) + "\n")
    for row in gone:
        for sub in ("trajectories", "decisions"):
            (out / sub / f"{row['key']}.npy").unlink(missing_ok=True)
    scenes = {r["scene"] for r in rows}
    for policy in drop:  # exactly its GIFs: <policy>_<scene>.gif (cso's, never cso_v2's)
        for scene in scenes:
            (out / "gifs" / f"{policy}_{scene}.gif").unlink(missing_ok=True)
    return len(gone)


def _save_npy(path: Path, array: np.ndarray) -> None:
    with atomic_open(path, "wb") as f:
        np.save(f, array)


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
            regime (:func:`check_folder_sensor`) or of other settings (:func:`check_settings`),
            the tasks mix regimes, or another run is writing into ``out``; all before any work.
    """
    _check_count("workers", workers)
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
    held = {key_goal(k) for k in done_keys(out)}
    if tasks and held - goals:
        raise ValueError(
            f"{out / 'episodes.csv'} holds episodes with coverage goal "
            f"{', '.join(sorted(map(_goal_name, held - goals)))}, not "
            f"{_goal_name(next(iter(goals)))}: one results folder holds one goal; evaluate "
            "into another --out folder"
        )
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
    _drop_unfinished_curves(out, done)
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
        key = row["key"]
        _save_npy(out / "trajectories" / f"{key}.npy", result.trajectory)
        _save_npy(out / "decisions" / f"{key}.npy", result.decision_ms)
        _append(out / "curves.csv", CURVE_COLUMNS, result.curve)
        _append(out / "episodes.csv", EPISODE_COLUMNS, [row])  # last: marks the task done
        bar.set_postfix_str(f"{row['policy']} {row['scene']} {row['final_coverage']:.2f}")
        bar.update()

    for result in executor.imap_unordered(run_task, todo):
        record(result)
    bar.close()
    return len(todo)
