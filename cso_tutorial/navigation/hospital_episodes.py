"""Episodes in hospital layouts: the layout cache, the goal-distance check, the start/goal draw.

:class:`~cso_tutorial.navigation.complex_env.ShortRangeNavEnv` draws each episode here
(:func:`draw_episode`): a start cell with room to turn, a goal at a drawn straight-line distance
in the start's connected component (:func:`draw_goal`), reachable within ``max_detour`` times
that distance, and the robot placed without touching anything (:func:`place_robot`). Every draw
comes from the generator passed in, the env's ``np_random``.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..world.floorplan import FloorPlan
from ..world.sim import World
from .episode import COLLISION_RANGE, Episode
from .hospital import (
    PASS_CLEARANCE,
    SIZE_X,
    SIZE_Y,
    NavMasks,
    generate_hospital,
    geodesic_from,
    nav_masks,
)

#: The farthest apart a start and a goal can be: the diagonal of the largest hospital layout
#: (metres); a ``goal_distance`` beyond it could never be drawn.
MAX_GOAL_DISTANCE = math.hypot(SIZE_X[1], SIZE_Y[1])


@lru_cache(maxsize=512)
def hospital_layout(seed: int) -> tuple[FloorPlan, NavMasks]:
    """The hospital plan of ``seed`` and its sampling masks, generated once per process."""
    plan = generate_hospital(seed)
    return plan, nav_masks(plan)


def check_goal_distance(goal_distance) -> tuple[float, float]:
    """``goal_distance`` as a ``(min, max)`` pair of floats, metres, or a ValueError.

    Both must be finite real numbers (not bools, not strings) with
    ``0 < min <= max <= MAX_GOAL_DISTANCE``: no layout holds a start and a goal farther apart.
    """
    try:
        lo, hi = goal_distance
    except (TypeError, ValueError):
        raise ValueError(
            f"goal_distance must be a pair (min, max) of metres, got {goal_distance!r}"
        ) from None
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise ValueError(
                f"goal_distance must be two numbers (min, max) in metres, got {goal_distance!r}"
            )
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi <= MAX_GOAL_DISTANCE):
        raise ValueError(
            f"goal_distance must be (min, max) with 0 < min <= max <= {MAX_GOAL_DISTANCE:.2f} "
            f"metres (the diagonal of the largest hospital layout), got {goal_distance!r}"
        )
    return lo, hi


def draw_episode(
    rng: np.random.Generator,
    plan: FloorPlan,
    masks: NavMasks,
    world: World,
    k: int,
    *,
    goal_distance: tuple[float, float],
    max_detour: float,
    start_tries: int,
    goal_tries: int,
) -> Episode | None:
    """An episode in layout ``k`` (``plan``, its ``masks`` and ``world``), or None.

    Up to ``start_tries`` times: draw a start cell and heading, draw a goal for it
    (:func:`draw_goal`), and place the robot there (:func:`place_robot`); the first start that
    gets both is the episode.
    """
    for _ in range(start_tries):
        i, j = masks.start_cells[int(rng.integers(len(masks.start_cells)))]
        x, y = (float(v) for v in plan.cell_to_world(i, j))
        th = float(rng.uniform(-math.pi, math.pi))
        drawn = draw_goal(
            rng,
            plan,
            masks,
            x,
            y,
            label=masks.component[i, j],
            goal_distance=goal_distance,
            max_detour=max_detour,
            tries=goal_tries,
        )
        if drawn is None:
            continue
        goal, geodesic = drawn
        pose = (x, y, th)
        ranges = place_robot(world, pose)
        if ranges is None:
            continue
        return Episode(k, pose, goal, geodesic, ranges)
    return None


def draw_goal(
    rng: np.random.Generator,
    plan: FloorPlan,
    masks: NavMasks,
    x: float,
    y: float,
    *,
    label: int,
    goal_distance: tuple[float, float],
    max_detour: float,
    tries: int,
) -> tuple[tuple[float, float], float] | None:
    """A reachable goal for the start ``(x, y)`` and its geodesic distance, or None.

    Candidates are drawn by distance (uniform in ``goal_distance``) and bearing (``tries`` of
    them). A candidate must be a goal cell of the start's component (``label``); on a free
    straight segment (every point with path clearance, :func:`segment_clear`) its geodesic is the
    straight distance, otherwise the Fast Marching distance from the start (computed once per
    start, only when needed) must stay within ``max_detour`` times the straight distance.
    """
    lo, hi = goal_distance
    f = masks.coarse
    geo = None
    for _ in range(tries):
        d = float(rng.uniform(lo, hi))
        a = float(rng.uniform(-math.pi, math.pi))
        gx, gy = x + d * math.cos(a), y + d * math.sin(a)
        gi, gj = (int(v) for v in plan.world_to_cell(gx, gy))
        if not (
            plan.in_bounds_cell(gi, gj)
            and masks.goal_ok[gi, gj]
            and masks.component[gi, gj] == label
        ):
            continue
        if segment_clear(plan, masks, x, y, gx, gy, d):
            return (gx, gy), d
        if geo is None:
            geo = geodesic_from(plan, masks, x, y)
        bi, bj = min(gi // f, geo.shape[0] - 1), min(gj // f, geo.shape[1] - 1)
        if geo[bi, bj] <= max_detour * d:
            return (gx, gy), float(geo[bi, bj])
    return None


def place_robot(world: World, pose: tuple[float, float, float]) -> np.ndarray | None:
    """Put the robot at ``pose``; its lidar ranges (metres), or None if the pose is unfit.

    Unfit: the footprint overlaps an obstacle, or a beam reads less than 5 cm above the
    collision range (the episode would end at once).
    """
    try:
        world.reset(pose)
    except ValueError:
        return None
    ranges = world.scan().ranges
    if ranges.min() < COLLISION_RANGE + 0.05:
        return None
    return ranges


def segment_clear(
    plan: FloorPlan, masks: NavMasks, x0: float, y0: float, x1: float, y1: float, length: float
) -> bool:
    """True if every point (every 5 cm) of the segment has clearance >= PASS_CLEARANCE."""
    t = np.linspace(0.0, 1.0, max(2, int(length / plan.resolution) + 1))
    i, j = plan.world_to_cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
    return bool((masks.clearance[i, j] >= PASS_CLEARANCE).all())
