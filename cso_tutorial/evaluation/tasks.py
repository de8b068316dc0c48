"""The tasks of an evaluation: one :class:`Task` per (policy, scene, map, step budget, episode).

:func:`make_tasks` checks every name, map and count before any episode runs, and makes each
task once (by its :func:`~.task_keys.task_key`). Episode ``k`` (the ``seed``) starts from the
plan's start for ``k = 0`` and from a seeded random traversable pose otherwise
(:func:`~cso_tutorial.exploration.env.start_pose`), so every policy's episode ``k`` of a scene
starts from the same pose.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exploration.config import DEFAULT_SENSOR, check_sensor
from ..exploration.policies import check_policy_name
from ..world.floorplan import FloorPlan
from ..world.generate import generate_floorplan
from ..world.mapio import load_map
from .task_keys import GENERATED_MAP_ID, check_coverage_goal, map_id, task_key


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


def check_count(name: str, value) -> int:
    """``value`` if it is an int >= 1 (not a bool), else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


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
    coverage_goal = _check_task_settings(policies, episodes, max_steps, sensor, coverage_goal)
    places = _places(scenes, maps)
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


def _check_task_settings(
    policies: Sequence[str],
    episodes,
    max_steps,
    sensor: str,
    coverage_goal,
) -> float | None:
    """:func:`make_tasks`'s checks of everything but the scenes and maps; returns the checked
    coverage goal."""
    check_sensor(sensor)
    coverage_goal = check_coverage_goal(coverage_goal)
    check_count("episodes", episodes)
    if max_steps is not None:
        check_count("max_steps", max_steps)
    if not policies:
        raise ValueError("no policies given")
    for name in policies:
        check_policy_name(name)
    return coverage_goal


def _places(scenes: Iterable, maps: Sequence[str | Path]) -> list[dict]:
    """The :class:`Task` fields of every scene and map file (each map loaded, so that a bad file
    fails before any work).

    Raises:
        ValueError: a bad map, or neither scenes nor maps.
        FileNotFoundError: a map file does not exist.
    """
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
    return places
