"""A diff-drive robot without physics: the pymunk world's motion without its contact solver.

:class:`KinematicWorld` stands in for :class:`~cso_tutorial.world.sim.World` where the state must
be copyable (a ``pymunk.Space`` can be neither copied nor pickled): the decision-level model of
an exploration episode (:class:`~cso_tutorial.exploration.decision_model.DecisionModel`) runs its
lookahead branches in it. It integrates each command as the pymunk world does (same substeps,
same explicit update, same unwrapped angle) and stops the robot at the last substep before its
footprint would touch a solid cell or a circle of the plan; scans are ray-cast on the ground
truth with the given sensor.

It is not the batched fast path of :mod:`.batch`, which steps real pymunk worlds (their bodies
and spaces) and tests contacts against the plan's wall rectangles: the two stop a robot at
different places near a wall and cannot stand in for each other.
"""

from __future__ import annotations

import math

import numpy as np

from .floorplan import FloorPlan
from .footprint import footprint_perimeter_cells
from .lidar import Lidar, LidarScan, RayCaster
from .robots import RobotSpec
from .sim import StepResult, wrap_angle

#: Largest motion of any footprint point between two poses checked against the ground truth
#: during a local step, metres (the pymunk world's substep).
MAX_SUBSTEP_M = 0.02


class KinematicWorld:
    """A stand-in for :class:`~cso_tutorial.world.World`: diff-drive motion without contacts,
    and ground-truth scans.

    The motion is the pymunk world's integration without its contact solver: each local step is
    split into the same substeps (no point of the robot moves more than 2 cm in one), and each
    substep moves the centre along the heading at the substep's start and then turns (pymunk's
    explicit position update with the velocity set from the current angle), on the same
    unwrapped angle as the pymunk body (``angle``; ``pose`` holds it wrapped). The robot stops at
    the last substep before its footprint would touch a solid cell or a circle of the plan,
    where pymunk's contacts would let it slide along; the local policy never drives into known
    obstacles, so that only happens with obstacles not mapped yet, and rarely.

    Args:
        plan: The ground truth: its solid cells and circles stop the robot, its boxes and
            circles are what the sensor sees.
        robot: Footprint and speed limits.
        lidar: The range sensor with its mount offset (the env's ``world.lidar``: a 360-degree
            lidar or a narrow depth-camera fan, any :class:`~cso_tutorial.world.LidarSpec`).
        dt: Seconds per :meth:`step`.
        pose: Start pose ``(x, y, theta)``, metres and radians.
        caster: A ray caster of ``plan`` to share (built from the plan if None).
        angle: The unwrapped heading, radians (the pymunk body's ``angle``; default
            ``pose[2]``).
    """

    def __init__(
        self,
        plan: FloorPlan,
        robot: RobotSpec,
        lidar: Lidar,
        dt: float,
        pose: tuple[float, float, float],
        caster: RayCaster | None = None,
        angle: float | None = None,
    ) -> None:
        if not dt > 0:
            raise ValueError(f"KinematicWorld.dt must be > 0 seconds, got {dt}")
        if len(pose) != 3 or not all(math.isfinite(float(p)) for p in pose):
            raise ValueError(f"KinematicWorld.pose must be 3 finite numbers, got {pose!r}")
        self.plan, self.robot, self.dt, self.lidar = plan, robot, float(dt), lidar
        self.caster = caster if caster is not None else RayCaster(plan.boxes, plan.circles)
        self.x, self.y = float(pose[0]), float(pose[1])
        self.angle = float(pose[2]) if angle is None else float(angle)
        reach = max(robot.v_max * dt, robot.w_max * dt * robot.radius)
        self.substeps = max(1, math.ceil(reach / MAX_SUBSTEP_M))

    @property
    def pose(self) -> tuple[float, float, float]:
        """Robot pose ``(x, y, theta)``: metres, radians in ``[-pi, pi)``."""
        return (self.x, self.y, float(wrap_angle(self.angle)))

    @pose.setter
    def pose(self, pose: tuple[float, float, float]) -> None:
        self.x, self.y, self.angle = float(pose[0]), float(pose[1]), float(pose[2])

    def clip_command(self, v: float, w: float) -> tuple[float, float]:
        """``(v, w)`` clipped to the robot's limits (m/s, rad/s), as the pymunk world does."""
        r = self.robot
        return (min(max(float(v), r.v_min), r.v_max), min(max(float(w), -r.w_max), r.w_max))

    def step(self, v: float, w: float) -> StepResult:
        """Drive ``(v, w)`` (m/s, rad/s; clipped to the robot's limits) for ``dt`` seconds,
        stopping at the last substep before the footprint would touch the ground truth
        (``collided`` then)."""
        v, w = self.clip_command(v, w)
        n = self.substeps
        h = self.dt / n
        x, y, a = self.x, self.y, self.angle
        poses = np.empty((n, 3))
        for k in range(n):
            x, y, a = x + v * math.cos(a) * h, y + v * math.sin(a) * h, a + w * h
            poses[k] = x, y, a
        hit = self.hits(poses)
        done = int(np.argmax(hit)) if hit.any() else n
        if done:
            self.x, self.y, self.angle = (float(c) for c in poses[done - 1])
        return StepResult(self.pose, done < n, abs(v) * h * done)

    def hits(self, poses: np.ndarray) -> np.ndarray:
        """``(P,)`` bool: the footprint at each pose ``(P, 3)`` overlaps a solid cell of the plan
        (its perimeter sampled every half cell), leaves the grid, or overlaps a circle."""
        plan, robot = self.plan, self.robot
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        hl, hw = 0.5 * robot.length, 0.5 * robot.width
        i, j = footprint_perimeter_cells(poses, plan.resolution, plan.origin, robot)
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        h, w = plan.shape
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        solid = plan.solid[np.clip(i, 0, h - 1), np.clip(j, 0, w - 1)]
        hit = (~inside | solid).any(axis=1)
        circles = plan.circles
        if len(circles):
            # Signed distance from each circle centre to the rectangle, in each pose's frame.
            dx = circles[None, :, 0] - poses[:, 0:1]
            dy = circles[None, :, 1] - poses[:, 1:2]
            qx = np.abs(c * dx + s * dy) - hl
            qy = np.abs(-s * dx + c * dy) - hw
            outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
            signed = outside + np.minimum(np.maximum(qx, qy), 0.0)
            hit |= (signed < circles[None, :, 2]).any(axis=1)
        return hit

    def scan(self, rng: np.random.Generator | None = None) -> LidarScan:
        """One scan from the current pose (the spec's noise drawn from ``rng`` if given)."""
        return self.lidar.scan(self.caster, self.pose, rng)


__all__ = ["MAX_SUBSTEP_M", "KinematicWorld"]
