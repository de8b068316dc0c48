"""A scripted go-to-goal controller with lidar gap selection, the reference for learned policies.

The controller sees exactly what the agent sees (the normalised observation of
:class:`~cso_tutorial.navigation.complex_env.ShortRangeNavEnv`) and works like a follow-the-gap
planner:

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
from .actions import normalise_command
from .goal_observation import R_SCALE
from .guide import descend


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


class GeodesicExpert:
    """A privileged teacher: the gap follower steering at a point of the geodesic path.

    It reads what no policy is given: the env's map, the robot's pose and the episode's geodesic
    distance field to the goal (:meth:`~cso_tutorial.navigation.complex_env.ShortRangeNavEnv.
    geodesic_potential`, Fast Marching around the obstacles). Each step it walks down the field
    from the robot's 0.2 m block (steepest descent over the 8 neighbours) until the walk is
    ``carrot`` metres from the robot, and gives :class:`GapFollower` that point as its goal (its
    bearing, and the smaller of its distance and the goal's). So it heads for the door that leads
    to the goal rather than at the wall between, and the gap selection still keeps the body off
    obstacles. Where the walk reaches the goal's block first, it steers at the goal itself.

    It is the teacher of the study's ``--bc-expert geodesic`` warm start (imitation with
    DAgger, :mod:`~cso_tutorial.navigation.warmstart`): the student sees only the observation.

    Args:
        env: The :class:`~cso_tutorial.navigation.complex_env.ShortRangeNavEnv` it drives (or a
            wrapper of it); it reads ``env.unwrapped``.
        carrot: Distance of the steering point along the geodesic path, metres (> 0).
        **gap_kwargs: Arguments of the :class:`GapFollower` it steers with.
    """

    def __init__(self, env, carrot: float = 0.8, **gap_kwargs) -> None:
        if not carrot > 0:
            raise ValueError(f"carrot must be > 0 metres, got {carrot}")
        self.env = env.unwrapped
        if not hasattr(self.env, "geodesic_potential"):
            raise ValueError(
                "GeodesicExpert needs the complex env (ShortRangeNavEnv, a map to plan on), got "
                f"{type(self.env).__name__}"
            )
        self.carrot = float(carrot)
        self.follower = GapFollower(**gap_kwargs)
        self._field = None
        self._episode = None

    def reset(self) -> None:
        """Forget the episode's field and the follower's turning side (call at each start)."""
        self.follower.reset()
        self._field = None

    def field(self):
        """The current episode's :class:`~cso_tutorial.navigation.shaping.GeodesicPotential`
        (built on the first call of an episode: about a millisecond)."""
        env = self.env
        key = (env.layout_index, env.goal)
        if self._field is None or self._episode != key:
            self._field, self._episode = env.geodesic_potential(), key
        return self._field

    def steering_point(self, x: float, y: float) -> tuple[float, float]:
        """The point ``carrot`` metres along the geodesic descent from ``(x, y)``, or the goal."""
        potential = self.field()
        goal = self.env.goal
        if math.hypot(goal[0] - x, goal[1] - y) <= self.carrot:
            return goal
        point = descend(
            potential.distance, potential.plan.origin, potential.block, x, y, self.carrot
        )
        return goal if point is None else point

    def command(self, obs: np.ndarray) -> tuple[float, float]:
        """``(v, w)`` in m/s and rad/s: the follower's command toward :meth:`steering_point`."""
        x, y, th = self.env.world.pose
        px, py = self.steering_point(x, y)
        bearing = (math.atan2(py - y, px - x) - th + math.pi) % (2 * math.pi) - math.pi
        goal = self.env.goal
        r = min(math.hypot(goal[0] - x, goal[1] - y), math.hypot(px - x, py - y))
        steer = np.array(obs, dtype=np.float32)
        steer[0], steer[1] = r / R_SCALE, bearing / math.pi
        return self.follower.command(steer)

    def predict(self, obs: np.ndarray, state=None, episode_start=None, deterministic: bool = True):
        """SB3-style ``predict`` for one observation of the env it drives."""
        v, w = self.command(np.asarray(obs))
        return normalise_command(v, w), None
