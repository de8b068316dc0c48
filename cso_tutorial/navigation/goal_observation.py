"""The goal part of every navigation observation: its distance and bearing, scaled.

Entries 0 and 1 of both envs' observations are the polar coordinates of the goal (or of a
guide's waypoint) in the robot frame: ``r / R_SCALE`` with ``r`` capped at ``R_MAX`` metres, and
the bearing over pi. :func:`polar_observation` builds an observation with them in place (the
envs fill the rest: the lidar ranges of the complex env).
"""

from __future__ import annotations

import math

import numpy as np

#: Goal distance r is reported up to this (metres), the paper's observation bound.
R_MAX = 60.0
#: Normalisation of the goal distance: observation = r / R_SCALE, in [0, R_MAX / R_SCALE].
R_SCALE = 10.0


def goal_range_bearing(
    pose: tuple[float, float, float], goal: tuple[float, float]
) -> tuple[float, float]:
    """Goal distance ``r`` (metres, at most ``R_MAX``) and bearing (radians, robot frame, CCW).

    The bearing is wrapped to ``[-pi, pi)``.
    """
    x, y, th = pose
    dx, dy = goal[0] - x, goal[1] - y
    r = min(math.hypot(dx, dy), R_MAX)
    bearing = (math.atan2(dy, dx) - th + math.pi) % (2.0 * math.pi) - math.pi
    return r, bearing


def polar_observation(
    pose: tuple[float, float, float], target: tuple[float, float], size: int
) -> np.ndarray:
    """A float32 observation of ``size`` entries with the polar coordinates of ``target`` in 0 and
    1: ``r / R_SCALE`` and the bearing over pi (the other entries are left for the caller).

    Every entry is inside the space by construction (r <= R_MAX, bearing in [-pi, pi)): no
    clip needed.
    """
    r, bearing = goal_range_bearing(pose, target)
    obs = np.empty(size, dtype=np.float32)
    obs[0] = r / R_SCALE
    obs[1] = max(bearing / math.pi, -1.0)
    return obs
