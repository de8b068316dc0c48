"""A results folder's tables and what they already hold: its columns, its done tasks, its one
regime and its one coverage goal.

A results folder holds ``episodes.csv`` (one row per finished task, :data:`EPISODE_COLUMNS`) and
``curves.csv`` (:data:`CURVE_COLUMNS`). Folders of the older layout (rows keyed
``<policy>__<scene>__<seed>`` only, no ``key`` column) can still be read by
:mod:`~cso_tutorial.evaluation.report`, but not resumed into: :func:`check_results_folder`
refuses them with a clear error.
"""

from __future__ import annotations

import csv
from pathlib import Path

from .task_keys import goal_name, key_goal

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


def csv_header(path: Path) -> list[str] | None:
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
        header = csv_header(path)
        if header is not None and header != list(columns):
            raise ValueError(
                f"{path} has the columns {','.join(header)}, not this version's "
                f"{','.join(columns)}: it was written by an older evaluate (results keyed by "
                "policy, scene and seed only); evaluate into a new --out folder, or move the "
                "old results away first"
            )


def column_values(out: Path, column: str) -> set[str]:
    """The values of ``column`` over the rows of ``out/episodes.csv`` (empty when there are
    none).

    Raises:
        ValueError: ``episodes.csv`` is not of this version (:func:`check_results_folder`).
    """
    path = Path(out) / "episodes.csv"
    if csv_header(path) is None:
        return set()
    check_results_folder(out)
    with path.open(newline="") as f:
        return {r[column] for r in csv.DictReader(f)}


def folder_sensors(out: Path) -> set[str]:
    """The regimes of the rows in ``out/episodes.csv`` (empty when there are none)."""
    return column_values(out, "sensor")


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


def done_keys(out: Path) -> set[str]:
    """Keys of the tasks already in ``out/episodes.csv`` (:func:`~.task_keys.task_key`, its
    ``key`` column).

    Raises:
        ValueError: ``episodes.csv`` is not of this version (:func:`check_results_folder`).
    """
    return column_values(out, "key")


def check_folder_goal(out: Path, goals: set[float | None]) -> None:
    """Refuse to resume into ``out`` when its ``episodes.csv`` holds episodes of a coverage goal
    not in ``goals`` (the one goal of the tasks to run; empty when there are none, which
    refuses nothing).

    Raises:
        ValueError: naming the folder, its goals and the one asked for.
    """
    held = {key_goal(k) for k in done_keys(out)}
    if goals and held - goals:
        raise ValueError(
            f"{Path(out) / 'episodes.csv'} holds episodes with coverage goal "
            f"{', '.join(sorted(map(goal_name, held - goals)))}, not "
            f"{goal_name(next(iter(goals)))}: one results folder holds one goal; evaluate "
            "into another --out folder"
        )
