"""One global decision's state: frontiers, their distance and entropy, the valid-distance mask.

:func:`decide` builds a :class:`Decision` from the known map and the robot pose, the way the
CSO paper's global step sees the world: the traversable map (known free, obstacles inflated by
the local policy's margin), the frontier clusters (:mod:`cso_tutorial.mapping.frontiers`), one
FMM geodesic field from the robot (:mod:`cso_tutorial.planning.fmm`), each cluster's goal cell
(its reachable cell nearest the robot; frontier cells near a blacklisted goal are unreachable),
the frontier-based entropy at the goal cells, and the valid-distance-range mask; rows sorted by
distance, ties by information, truncated to ``F_MAX``. Each stage is timed.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..mapping.entropy import frontier_entropy
from ..mapping.frontiers import frontier_clusters, frontier_mask
from ..mapping.occupancy import OccupancyGrid
from ..planning.fmm import DistanceField, geodesic_field, traversable_map, world_to_fractional_ij
from ..world.floorplan import FloorPlan
from .config import ExplorationConfig
from .observation import F_MAX, valid_distance_mask


@dataclass
class Decision:
    """The state of one global decision (frontier rows in observation order).

    Attributes:
        distance_m: ``(F,)`` geodesic distance robot -> frontier goal cell, ``inf`` unreachable.
        info_bits_m2: ``(F,)`` frontier-based entropy at the goal cell, bit m^2.
        size_m: ``(F,)`` cluster length, metres (cells x resolution).
        goal_ij: ``(F, 2)`` goal cells: each cluster's reachable cell nearest the robot.
        goal_xy: ``(F, 2)`` the goal cells' centres, metres.
        valid: ``(F,)`` bool valid-distance-range mask.
        frontier: ``(H, W)`` frontier mask.
        traversable: ``(H, W)`` traversable map.
        distance_field: Geodesic distance from the robot (``.full()`` for the ``(H, W)``
            array in metres).
        n_clusters: Frontier clusters found before truncation to ``F_MAX``.
        state_ms: Wall time to build this state (frontiers, entropy, FMM, mask), ms.
        timings_ms: ``state_ms`` by stage: traversable, frontiers, fmm, distances, entropy,
            mask (stages that did not run are absent).
    """

    distance_m: np.ndarray
    info_bits_m2: np.ndarray
    size_m: np.ndarray
    goal_ij: np.ndarray
    goal_xy: np.ndarray
    valid: np.ndarray
    frontier: np.ndarray
    traversable: np.ndarray
    distance_field: DistanceField
    n_clusters: int
    state_ms: float
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.distance_m)


class Stopwatch:
    """Lap times in ms since the previous lap (``laps``) and in total (``total_ms``)."""

    def __init__(self) -> None:
        self.t0 = self.t = time.perf_counter()
        self.laps: dict[str, float] = {}

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = (now - self.t) * 1e3
        self.t = now

    @property
    def total_ms(self) -> float:
        return (self.t - self.t0) * 1e3


def decide(
    config: ExplorationConfig,
    grid: OccupancyGrid,
    plan: FloorPlan,
    pose: tuple[float, float, float],
    inflation_m: float,
    blacklist: Sequence[tuple[float, float]],
) -> Decision:
    """The decision at ``pose`` on the known map ``grid`` (of ``plan``'s geometry): frontiers,
    their distances and entropy, and the valid-distance mask, timed. Frontier cells within
    ``config.blacklist_radius_m`` of a ``blacklist`` goal are unreachable."""
    clock = Stopwatch()
    res = plan.resolution
    trav = traversable_map(grid.free, grid.occupied, inflation_m, res)
    clock.lap("traversable")
    fmask = frontier_mask(grid, config.frontier_dilation_m)
    clusters = frontier_clusters(fmask, config.min_frontier_cells)
    clock.lap("frontiers")
    x, y, _ = pose
    dfield = geodesic_field(
        trav, world_to_fractional_ij(x, y, plan.origin, res), res, max_cells=config.max_cells
    )
    clock.lap("fmm")
    n = len(clusters)
    if n:
        sizes = np.array([c.size for c in clusters])
        cells = np.concatenate([c.cells for c in clusters])
        d = dfield.at_ij(cells)
        if blacklist:
            cx, cy = plan.cell_to_world(cells[:, 0], cells[:, 1])
            bl = np.asarray(blacklist)
            near = np.hypot(cx[:, None] - bl[None, :, 0], cy[:, None] - bl[None, :, 1])
            d[(near <= config.blacklist_radius_m).any(axis=1)] = np.inf
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        # Per cluster: the reachable cell nearest the robot (its representative point when
        # none is reachable).
        dist = np.minimum.reduceat(d, starts)
        pos = np.array(
            [s + int(np.argmin(d[s : s + m])) for s, m in zip(starts, sizes, strict=True)]
        )
        goal = cells[pos]
        unreachable = ~np.isfinite(dist)
        goal[unreachable] = np.stack([c.point_ij for c in clusters])[unreachable]
        clock.lap("distances")
        info = frontier_entropy(grid, goal, config.r_info_m)
        clock.lap("entropy")
        order = np.lexsort((-info, dist))[:F_MAX]  # nearest first, ties: most information
        dist, info, goal, sizes = dist[order], info[order], goal[order], sizes[order]
        valid = valid_distance_mask(dist, config.delta_m)
    else:
        dist, info = np.zeros(0), np.zeros(0)
        goal, sizes, valid = np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(0, bool)
    gx, gy = plan.cell_to_world(goal[:, 0], goal[:, 1])
    clock.lap("mask")
    return Decision(
        dist,
        info,
        sizes * res,
        goal,
        np.stack([gx, gy], axis=1),
        valid,
        fmask,
        trav,
        dfield,
        n,
        clock.total_ms,
        clock.laps,
    )


def private_copy(decision: Decision) -> Decision:
    """A shallow copy of ``decision`` whose distance field has its own cache (reading the
    full field of the copy must not fill the cache of the original)."""
    other = copy.copy(decision)
    other.distance_field = copy.copy(decision.distance_field)
    return other
