"""The key of an evaluation task: what names one episode's rows and files (:func:`task_key`).

::

    <policy>__<scene>__<map id>__steps-<budget>__<seed>
    greedy-dist__small-300__generated__steps-default__0
    random__office__sha-3fa2c1d09e8b__steps-60__0

``<map id>`` is :data:`GENERATED_MAP_ID` for a generated scene and :func:`map_id` of a map
file's loaded content otherwise; a coverage goal other than the env's default adds
``goal-<g>__`` before the seed (:func:`key_goal` reads it back).
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..world.floorplan import FloorPlan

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


def goal_name(goal: float | None) -> str:
    """A coverage goal as messages name it: ``the default`` for None, else its ``%g``."""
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
