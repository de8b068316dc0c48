"""The local policy's safety net: never drive into a known obstacle.

:func:`arc_poses` samples the unicycle arc a command ``(v, w)`` drives for ``dt`` seconds,
:func:`footprint_hits` tests the robot footprint at those poses against the occupied cells, and
:class:`Safety` combines both with a clearance floor for the commands from one pose (see its
docstring for the rule).
"""

from __future__ import annotations

import copy
import math
from typing import Protocol

import numpy as np

from ..world.footprint import footprint_perimeter_cells
from ..world.robots import RobotSpec
from .local_types import LocalPolicyConfig


def grid_cell(
    x: float, y: float, origin: tuple[float, float], resolution: float
) -> tuple[int, int]:
    """The cell ``(i, j)`` (row, column) holding the world point ``(x, y)``, metres, of a grid
    whose cell ``(0, 0)`` has its lower-left corner at ``origin``; may lie off the grid."""
    return (
        int(math.floor((y - origin[1]) / resolution)),
        int(math.floor((x - origin[0]) / resolution)),
    )


def arc_poses(
    pose: tuple[float, float, float], v: float, w: float, dt: float, n: int
) -> np.ndarray:
    """``(n, 3)`` poses along the unicycle arc driven by ``(v, w)`` for ``dt`` seconds, end
    included (start excluded)."""
    x, y, th = pose
    t = dt * np.arange(1, n + 1) / n
    ths = th + w * t
    if abs(w) < 1e-9:
        xs, ys = x + v * t * math.cos(th), y + v * t * math.sin(th)
    else:
        xs = x + v / w * (np.sin(ths) - math.sin(th))
        ys = y - v / w * (np.cos(ths) - math.cos(th))
    return np.stack([xs, ys, ths], axis=1)


def footprint_hits(
    poses: np.ndarray,
    occupied: np.ndarray,
    resolution: float,
    origin: tuple[float, float],
    robot: RobotSpec,
    margin_m: float = 0.0,
) -> bool:
    """True if the footprint (inflated by ``margin_m``) at any of ``poses`` (P, 3) touches an
    occupied cell or leaves the grid. The perimeter is sampled every half cell."""
    i, j = footprint_perimeter_cells(poses, resolution, origin, robot, margin_m)
    h, w = occupied.shape
    inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    if not inside.all():
        return True
    return bool(occupied[i, j].any())


class PolicyFrame(Protocol):
    """What :class:`Safety` reads of its :class:`~cso_tutorial.planning.local_policy.LocalPolicy`:
    the robot, the step length, the grid's frame and the tunables."""

    robot: RobotSpec
    dt: float
    resolution: float
    origin: tuple[float, float]
    config: LocalPolicyConfig

    @property
    def inflation_m(self) -> float: ...


class Safety:
    """Checks commands from one pose against the known obstacles near it.

    A command is safe when, along its arc, (1) the footprint inflated by ``safety_margin_m``
    touches no occupied cell (the bare footprint if the robot already is within the margin, or,
    with ``robust_turns``, for a turn in place), and
    (2) the centre's clearance never drops below ``min(inflation_m, clearance now)``: on open
    ground the robot stays where it can turn in place (circumscribed radius plus margin; the
    traversable map guarantees that much at every point of its cells); closer than that it
    may only move away.
    """

    def __init__(self, policy: PolicyFrame, pose, occupied: np.ndarray) -> None:
        self.p, self.pose, self.occupied = policy, tuple(float(a) for a in pose), occupied
        res, org = policy.resolution, policy.origin
        reach = policy.robot.v_max * policy.dt + policy.inflation_m + 2 * res
        i0, j0 = grid_cell(self.pose[0] - reach, self.pose[1] - reach, org, res)
        i1, j1 = grid_cell(self.pose[0] + reach, self.pose[1] + reach, org, res)
        h, w = occupied.shape
        i0, j0, i1, j1 = max(i0, 0), max(j0, 0), min(i1 + 1, h), min(j1 + 1, w)
        ii, jj = np.nonzero(occupied[i0:i1, j0:j1])
        self.obstacles = np.stack(
            [org[0] + (jj + j0 + 0.5) * res, org[1] + (ii + i0 + 0.5) * res], axis=1
        )
        margin = policy.config.safety_margin_m
        if margin > 0 and footprint_hits(
            np.asarray(self.pose)[None], occupied, res, org, policy.robot, margin
        ):
            margin = 0.0
        self.margin = margin
        self.bare_turns = bool(policy.config.robust_turns)
        now = self.clearance(np.asarray(self.pose)[None])[0]
        self.floor = min(policy.inflation_m, now) - 1e-3

    def turned(self, theta: float) -> Safety:
        """The same checks for the robot turned in place to heading ``theta`` (radians): the
        same obstacles and clearance floor (the centre does not move), the margin dropped if
        the footprint already is within it at that heading."""
        other = copy.copy(self)
        other.pose = (self.pose[0], self.pose[1], float(theta))
        p = self.p
        margin = p.config.safety_margin_m
        if margin > 0 and footprint_hits(
            np.asarray(other.pose)[None], self.occupied, p.resolution, p.origin, p.robot, margin
        ):
            margin = 0.0
        other.margin = margin
        return other

    def clearance(self, poses: np.ndarray) -> np.ndarray:
        """Distance from each pose's centre to the nearest occupied cell face (approx.), m."""
        if len(self.obstacles) == 0:
            return np.full(len(poses), np.inf)
        d = np.hypot(
            poses[:, None, 0] - self.obstacles[None, :, 0],
            poses[:, None, 1] - self.obstacles[None, :, 1],
        )
        return d.min(axis=1) - 0.5 * self.p.resolution

    def ok(self, v: float, w: float) -> bool:
        """True when ``(v, w)``, held for ``dt`` from this pose, keeps both rules of the class."""
        p = self.p
        reach = max(abs(v) * p.dt, abs(w) * p.dt * p.robot.radius)
        n = max(2, int(math.ceil(reach / (0.5 * p.resolution))))
        poses = arc_poses(self.pose, v, w, p.dt, n)
        margin = 0.0 if (v == 0.0 and self.bare_turns) else self.margin
        if footprint_hits(poses, self.occupied, p.resolution, p.origin, p.robot, margin):
            return False
        return bool(self.clearance(poses).min() >= self.floor)
