"""Where an exploration episode starts: checked start poses, seeded random ones, paired ones.

:func:`start_pose` gives episode ``k`` of a plan its start, the same for every policy and
regime (so their episodes are paired); :func:`random_start` draws one from the env's generator
(``ExplorationConfig.random_start``); :func:`check_start` refuses an ``options["start"]`` the
robot cannot explore from.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
from scipy import ndimage

from ..planning.fmm import traversable_map
from ..world.floorplan import FloorPlan
from .config import ExplorationConfig


def check_start(start, plan: FloorPlan) -> tuple[float, float, float]:
    """``options["start"]`` as an ``(x, y, theta)`` float tuple on the explorable free space of
    ``plan``, or a ValueError naming the pose and why (:func:`start_numbers`,
    :func:`off_explorable_space`). The footprint at the pose is checked by ``World.reset``."""
    pose = start_numbers(start)
    problem = off_explorable_space(plan, pose[0], pose[1])
    if problem is not None:
        raise ValueError(
            f"options['start'] {pose} is {problem} of plan {plan.name!r}; a start must lie on "
            "free space connected to the plan's start"
        )
    return pose


def start_numbers(start) -> tuple[float, float, float]:
    """``start`` as an ``(x, y, theta)`` tuple of finite floats, or a ValueError."""
    try:
        pose = tuple(float(v) for v in start)
    except (TypeError, ValueError):
        raise ValueError(
            f"options['start'] must be a pose (x, y, theta) in metres and radians, got {start!r}"
        ) from None
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise ValueError(f"options['start'] must be 3 finite numbers (x, y, theta), got {start!r}")
    return pose  # type: ignore[return-value]


def off_explorable_space(plan: FloorPlan, x: float, y: float) -> str | None:
    """Why the robot cannot start exploring ``plan`` at ``(x, y)`` (metres), or None.

    The centre must lie on a free cell outside every circle (:meth:`FloorPlan.obstacle_at`:
    not outside the map, not on an occupied or unknown cell, e.g. inside a thick wall, where the
    simulator has no wall to collide with) and in the plan's explorable region
    (:attr:`FloorPlan.reachable`, which the coverage counts): a free pocket cut off from the
    plan's start would explore nothing of it.
    """
    blocked = plan.obstacle_at(x, y)
    if blocked is not None:
        return blocked
    i, j = (int(v) for v in plan.world_to_cell(x, y))
    if not plan.reachable[i, j]:
        sx, sy = plan.start[:2]
        return f"on free cell ({i}, {j}), cut off from the plan's start ({sx:g}, {sy:g}) m"
    return None


#: Mixed into the generator seed of the random start poses (:func:`start_pose`).
START_SEED = 20_240_607


def start_pose(
    plan: FloorPlan, episode: int, config: ExplorationConfig | None = None
) -> tuple[float, float, float]:
    """The start pose of episode ``episode`` on ``plan``: the same for every policy and regime.

    Episode 0 starts at the plan's start; episode ``k >= 1`` at a seeded random pose: a cell
    where the robot can turn in place (the traversable map of the ground truth, inflated like the
    local policy's) in the connected region of the plan's start, and a uniform heading. The
    generator's seed is ``(START_SEED, k, CRC-32 of the plan's grid)``, so the pose depends on the
    plan and ``k`` only: the policies' episodes from it are paired.

    Args:
        plan: The floor plan.
        episode: Episode index, an integer >= 0.
        config: Gives the robot and the local policy's safety margin (default config if None).

    Raises:
        ValueError: ``episode`` is not an integer >= 0, or the robot fits nowhere on the plan.
    """
    if isinstance(episode, bool) or not isinstance(episode, int | np.integer) or episode < 0:
        raise ValueError(f"start_pose: episode must be an integer >= 0, got {episode!r}")
    if episode == 0:
        return tuple(float(v) for v in plan.start)  # type: ignore[return-value]
    cfg = config or ExplorationConfig()
    inflation = cfg.robot.radius + cfg.local.safety_margin_m
    trav = traversable_map(plan.free, plan.solid, inflation, plan.resolution) & plan.reachable
    labels, n = ndimage.label(trav)
    if n == 0:
        raise ValueError(f"plan {plan.name!r} has no cell where the robot fits")
    si, sj = plan.world_to_cell(plan.start[0], plan.start[1])
    label = int(labels[si, sj])
    if label == 0:  # the plan's start is off the inflated map: its largest region
        label = int(np.argmax(np.bincount(labels.ravel())[1:])) + 1
    ii, jj = np.nonzero(labels == label)
    crc = zlib.crc32(np.ascontiguousarray(plan.grid, dtype=np.int8).tobytes())
    rng = np.random.default_rng([START_SEED, int(episode), crc])
    k = int(rng.integers(ii.size))
    x, y = plan.cell_to_world(ii[k], jj[k])
    return float(x), float(y), float(rng.uniform(-np.pi, np.pi))


def random_start(
    plan: FloorPlan, inflation_m: float, rng: np.random.Generator
) -> tuple[float, float, float]:
    """A start pose drawn from ``rng``: a traversable cell of the ground truth (obstacles
    inflated by ``inflation_m``) in the plan's explorable region, and a uniform heading.

    Raises:
        ValueError: the robot fits nowhere on the plan.
    """
    trav = traversable_map(plan.free, plan.solid, inflation_m, plan.resolution)
    trav &= plan.reachable
    ii, jj = np.nonzero(trav)
    if ii.size == 0:
        raise ValueError(f"plan {plan.name!r} has no cell where the robot fits")
    k = int(rng.integers(ii.size))
    x, y = plan.cell_to_world(ii[k], jj[k])
    return float(x), float(y), float(rng.uniform(-np.pi, np.pi))
