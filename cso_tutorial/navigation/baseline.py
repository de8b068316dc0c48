"""A scripted go-to-goal controller with lidar gap selection, the reference for learned policies.

The controller sees exactly what the agent sees (the normalised observation of
:class:`~cso_tutorial.navigation.envs.ShortRangeNavEnv`) and works like a follow-the-gap planner:

1. Beam endpoints are moved into the robot-centre frame (the lidar sits 0.16 m ahead).
2. For every beam direction phi, the free length of a corridor of half width ``half_width`` along
   phi is the nearest endpoint inside that corridor (``free_length``).
3. The admissible direction (free length >= ``min(r, lookahead)``) closest to the goal bearing is
   steered to with ``w = k_turn * phi``; speed falls with the heading error and the free length
   straight ahead. With no admissible direction it turns in place toward the more open side,
   keeping that side until a direction opens (hysteresis against dithering).

It has no map and no memory beyond the turning side, so it fails where a reactive planner fails:
goals behind a wall whose door lies "away" from the goal, and dead ends.
"""

from __future__ import annotations

import math

import numpy as np

from ..world.robots import PIONEER_3AT, PIONEER_LIDAR
from .envs import R_SCALE, normalise_command


class GapFollower:
    """Go to the goal through the lidar gap nearest its bearing.

    Args:
        half_width: Half width of the corridor a direction must keep free, metres (robot half
            width 0.25 m plus a margin).
        lookahead: Free length a direction needs when the goal is farther, metres.
        k_turn: Proportional yaw gain, (rad/s) per rad of heading error.
        stop_range: Front free length (metres) below which the robot only turns.
    """

    def __init__(
        self,
        half_width: float = 0.36,
        lookahead: float = 1.5,
        k_turn: float = 1.5,
        stop_range: float = 0.45,
    ) -> None:
        if half_width <= 0 or lookahead <= 0 or k_turn <= 0 or stop_range < 0:
            raise ValueError("half_width, lookahead and k_turn must be > 0, stop_range >= 0")
        self.half_width = float(half_width)
        self.lookahead = float(lookahead)
        self.k_turn = float(k_turn)
        self.stop_range = float(stop_range)
        self.angles = PIONEER_LIDAR.angles()
        self._turn_side = 0.0

    def reset(self) -> None:
        """Forget the turning side (call at each episode start)."""
        self._turn_side = 0.0

    def free_length(self, ranges: np.ndarray) -> np.ndarray:
        """Free length (metres) of a ``half_width`` corridor from the robot centre along each beam.

        Args:
            ranges: ``(61,)`` lidar ranges in metres.
        """
        a = self.angles
        px = PIONEER_3AT.lidar_offset + ranges * np.cos(a)
        py = ranges * np.sin(a)
        c, s = np.cos(a)[:, None], np.sin(a)[:, None]
        along = c * px[None, :] + s * py[None, :]
        lateral = -s * px[None, :] + c * py[None, :]
        blocked = (np.abs(lateral) < self.half_width) & (along > 0.0)
        return np.where(blocked, along, PIONEER_LIDAR.range_max).min(axis=1)

    def command(self, obs: np.ndarray) -> tuple[float, float]:
        """``(v, w)`` in m/s and rad/s for one observation (2 or 63 values, see the env)."""
        r = float(obs[0]) * R_SCALE
        theta = float(obs[1]) * math.pi
        if len(obs) == 2:  # simplified env: no lidar, steer at the goal
            e = theta
            return max(math.cos(e), 0.0) ** 2, self.k_turn * e
        ranges = np.asarray(obs[2:], dtype=float) * R_SCALE
        free = self.free_length(ranges)
        need = min(r, self.lookahead)
        ok = free >= need
        mid = len(self.angles) // 2
        if abs(theta) > 0.5 * math.pi + 0.2:  # goal behind: turn toward it
            ok = ok & False
            side = math.copysign(1.0, theta)
            if self._turn_side == 0.0:
                self._turn_side = side
        if ok.any():
            target = min(max(theta, -0.5 * math.pi), 0.5 * math.pi)
            k = int(np.argmin(np.where(ok, np.abs(self.angles - target), np.inf)))
            e = float(self.angles[k])
            self._turn_side = 0.0
        else:
            if self._turn_side == 0.0:
                self._turn_side = 1.0 if free[mid:].mean() >= free[: mid + 1].mean() else -1.0
            return 0.0, self._turn_side
        front = float(free[mid])
        v = max(math.cos(e), 0.0) ** 2 * min(max((front - self.stop_range) / 1.0, 0.0), 1.0)
        return v, self.k_turn * e

    def predict(self, obs: np.ndarray, state=None, episode_start=None, deterministic: bool = True):
        """SB3-style ``predict``: the normalised action for ``obs`` and ``None`` as state."""
        obs = np.asarray(obs)
        if obs.ndim == 2:
            return np.stack([self.predict(o)[0] for o in obs]), None
        v, w = self.command(obs)
        return normalise_command(v, w), None
