"""The robot footprint's perimeter as grid cells: what collision and safety checks on a grid read.

:func:`perimeter_points` samples the rectangle's perimeter in the robot frame (one cached,
read-only array per footprint); :func:`footprint_perimeter_cells` places it at a batch of poses
and returns the grid cells it covers. The local policy's safety checks
(:mod:`cso_tutorial.planning.local_policy`, against the known obstacles) and the kinematic
world's contact test (:class:`~cso_tutorial.world.kinematic.KinematicWorld`, against the ground
truth) both read it.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .robots import RobotSpec


@functools.lru_cache(maxsize=32)
def perimeter_points(hl: float, hw: float, step: float) -> np.ndarray:
    """``(M, 2)`` points of a ``2 hl`` x ``2 hw`` rectangle's perimeter, about every ``step``, in
    the robot frame (read-only: one array per footprint, shared by every call)."""
    nl, nw = max(2, math.ceil(2 * hl / step) + 1), max(2, math.ceil(2 * hw / step) + 1)
    sl, sw = np.linspace(-hl, hl, nl), np.linspace(-hw, hw, nw)
    local = np.concatenate(
        [
            np.stack([sl, np.full(nl, hw)], 1),
            np.stack([sl, np.full(nl, -hw)], 1),
            np.stack([np.full(nw, hl), sw], 1),
            np.stack([np.full(nw, -hl), sw], 1),
        ]
    )
    local.setflags(write=False)
    return local


def footprint_perimeter_cells(
    poses: np.ndarray,
    resolution: float,
    origin: tuple[float, float],
    robot: RobotSpec,
    margin_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Grid cells ``(i, j)``, each ``(P, M)`` int64 (not bounds-checked), of the footprint's
    perimeter (inflated by ``margin_m``, sampled every half cell) at each of ``poses`` (P, 3)."""
    hl, hw = 0.5 * robot.length + margin_m, 0.5 * robot.width + margin_m
    local = perimeter_points(hl, hw, 0.5 * resolution)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    px = poses[:, 0:1] + c * local[None, :, 0] - s * local[None, :, 1]
    py = poses[:, 1:2] + s * local[None, :, 0] + c * local[None, :, 1]
    i = np.floor((py - origin[1]) / resolution).astype(np.int64)
    j = np.floor((px - origin[0]) / resolution).astype(np.int64)
    return i, j
