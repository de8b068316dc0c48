"""The pymunk simulation: static walls from a floor plan and one diff-drive robot.

Pitfalls handled here (from pymunk 7's documentation and issue tracker):

* The robot is a *dynamic* body whose velocity is set inside ``velocity_func``. pymunk integrates
  positions before it solves contacts, so setting ``body.velocity`` from outside before
  ``space.step`` lets the body tunnel; inside ``velocity_func`` the contact impulses still act on
  the commanded velocity.
* ``collision_slop`` is 2 mm instead of pymunk's 0.1 units (10 cm in metres).
* There is no continuous collision detection, so each ``step`` is split into substeps that move any
  point of the robot at most ``max_substep_m`` (2 cm by default, under half the thinnest wall,
  one 5 cm cell).
* The iterative contact solver can leave a few millimetres of overlap when the robot is wedged
  between two walls. After a step that touched a wall the deepest contact is read from the robot's
  arbiters; if it exceeds ``MAX_PENETRATION`` (5 mm) the whole step is undone (pose restored, robot
  stopped), so after every step the footprint overlaps no wall by more than that.
* A Space cannot be copied or pickled; ``reset`` moves the body instead of rebuilding the space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from .floorplan import FloorPlan
from .lidar import Lidar, LidarScan, RayCaster
from .robots import LIMO, LidarSpec, RobotSpec

_ROBOT_CATEGORY = 0b10
_WALL_CATEGORY = 0b01
#: Penetration (metres) below which a touching pose still counts as collision-free on reset.
RESET_TOLERANCE = 1e-6
#: Deepest overlap (metres) a step may leave; deeper steps are undone.
MAX_PENETRATION = 0.005


def wrap_angle(a):
    """Wrap radians to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class StepResult:
    """What one :meth:`World.step` did.

    Attributes:
        pose: Robot pose ``(x, y, theta)`` after the step (metres, radians in ``[-pi, pi)``).
        collided: True if the robot touched a wall during any substep.
        distance: Path length driven by the robot centre during the step, metres.
    """

    pose: tuple[float, float, float]
    collided: bool
    distance: float


class World:
    """A floor plan, a robot and (optionally) a lidar, stepped with ``(v, w)`` commands.

    Args:
        plan: The ground truth; its boxes and circles become static pymunk shapes.
        robot: Footprint and speed limits.
        lidar: Sensor spec, or None for no lidar.
        dt: Seconds per :meth:`step`.
        max_substep_m: Largest motion of any footprint point per physics substep, metres.
    """

    def __init__(
        self,
        plan: FloorPlan,
        robot: RobotSpec = LIMO,
        lidar: LidarSpec | None = None,
        dt: float = 0.1,
        max_substep_m: float = 0.02,
    ) -> None:
        if dt <= 0:
            raise ValueError(f"dt must be > 0 seconds, got {dt}")
        self.plan = plan
        self.robot = robot
        self.dt = float(dt)
        self.caster = RayCaster(plan.boxes, plan.circles)
        self.lidar = Lidar(lidar, robot.lidar_offset) if lidar is not None else None
        reach = max(robot.v_max * dt, robot.w_max * dt * robot.radius)
        self.substeps = max(1, math.ceil(reach / max_substep_m))
        self._cmd = (0.0, 0.0)
        self._build_space()
        self.reset(plan.start)

    # ------------------------------------------------------------------------- construction
    def _build_space(self) -> None:
        space = pymunk.Space()
        space.collision_slop = 0.002
        space.collision_bias = 1e-12  # push residual overlap out within a few substeps
        space.iterations = 20
        wall_filter = pymunk.ShapeFilter(categories=_WALL_CATEGORY)
        for xmin, ymin, xmax, ymax in self.plan.boxes:
            box = pymunk.Poly(
                space.static_body, [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]
            )
            box.friction, box.elasticity, box.filter = 0.0, 0.0, wall_filter
            space.add(box)
        for cx, cy, r in self.plan.circles:
            circle = pymunk.Circle(space.static_body, float(r), (float(cx), float(cy)))
            circle.friction, circle.elasticity, circle.filter = 0.0, 0.0, wall_filter
            space.add(circle)
        size = (self.robot.length, self.robot.width)
        body = pymunk.Body(self.robot.mass, pymunk.moment_for_box(self.robot.mass, size))
        body.velocity_func = self._velocity_func
        shape = pymunk.Poly(body, [tuple(p) for p in self.robot.footprint()])
        shape.friction, shape.elasticity = 0.0, 0.0
        shape.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY)
        space.add(body, shape)
        self.space, self.body, self.shape = space, body, shape

    def _velocity_func(self, body: pymunk.Body, gravity, damping, dt) -> None:
        v, w = self._cmd
        a = body.angle
        body.velocity = (v * math.cos(a), v * math.sin(a))
        body.angular_velocity = w

    # ------------------------------------------------------------------------------- state
    @property
    def pose(self) -> tuple[float, float, float]:
        """Robot pose ``(x, y, theta)``: metres, radians in ``[-pi, pi)``."""
        x, y = self.body.position
        return (float(x), float(y), float(wrap_angle(self.body.angle)))

    def penetration(self) -> float:
        """Deepest overlap of the footprint with any wall or circle right now, metres (0 if none).

        Walls are read from pymunk's contacts. Circles are measured geometrically (see
        :meth:`circle_overlap`): pymunk reports a positive contact distance for a circle whose
        centre lies inside the footprint, so a robot standing on a circle would read as free.
        """
        depth = 0.0
        for info in self.space.shape_query(self.shape):
            for point in info.contact_point_set.points:
                depth = max(depth, -point.distance)
        return max(depth, self.circle_overlap()[0])

    def circle_overlap(self) -> tuple[float, int | None]:
        """Deepest overlap of the footprint with one of the plan's circles, and that circle's index.

        Exact for the rectangular footprint: the circle's radius minus the signed distance from its
        centre to the rectangle (negative inside). Returns ``(0.0, None)`` when no circle overlaps.
        """
        circles = self.plan.circles
        if not len(circles):
            return 0.0, None
        x, y = self.body.position
        c, s = math.cos(self.body.angle), math.sin(self.body.angle)
        dx, dy = circles[:, 0] - x, circles[:, 1] - y
        u, v = c * dx + s * dy, -s * dx + c * dy  # circle centres in the robot frame
        qx = np.abs(u) - 0.5 * self.robot.length
        qy = np.abs(v) - 0.5 * self.robot.width
        outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
        signed = outside + np.minimum(np.maximum(qx, qy), 0.0)
        depth = circles[:, 2] - signed
        k = int(np.argmax(depth))
        return (float(depth[k]), k) if depth[k] > 0 else (0.0, None)

    def _depth_from_arbiters(self) -> float:
        arbiters: list = []
        self.body.each_arbiter(arbiters.append)
        return max(
            (-p.distance for arb in arbiters for p in arb.contact_point_set.points), default=0.0
        )

    def reset(self, pose: tuple[float, float, float] | None = None) -> tuple[float, float, float]:
        """Place the robot at ``pose`` (default: the plan's start) at rest.

        Raises:
            ValueError: the footprint at ``pose`` overlaps a wall or a circle, or leaves the map.
        """
        pose = self.plan.start if pose is None else pose
        x, y, th = (float(p) for p in pose)
        self.body.position = (x, y)
        self.body.angle = th
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0
        self._cmd = (0.0, 0.0)
        self.space.reindex_shapes_for_body(self.body)
        circle_depth, k = self.circle_overlap()
        if circle_depth > RESET_TOLERANCE:
            cx, cy, r = self.plan.circles[k]
            raise ValueError(
                f"start pose {(x, y, th)} of {self.robot.name} overlaps circle {k} "
                f"(x={cx:g}, y={cy:g}, r={r:g} m) of {self.plan.name!r} by {circle_depth:.3f} m; "
                "pick a pose in free space"
            )
        depth = self.penetration()
        if depth > RESET_TOLERANCE:
            raise ValueError(
                f"start pose {(x, y, th)} of {self.robot.name} overlaps a wall of "
                f"{self.plan.name!r} by {depth:.3f} m; pick a pose in free space"
            )
        return self.pose

    def place(self, pose: tuple[float, float, float]) -> None:
        """Move the robot to ``pose`` (``theta`` unwrapped is fine) without any check, at rest.

        The batched fast path (:func:`cso_tutorial.world.batch.drive`) moves the robot this
        way after computing the step itself; :meth:`reset` is the checked way to put it down.
        """
        x, y, th = (float(p) for p in pose)
        self.body.position = (x, y)
        self.body.angle = th
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.body)

    def clip_command(self, v: float, w: float) -> tuple[float, float]:
        """Clip ``(v, w)`` to the robot's limits ``[v_min, v_max]`` m/s and ``[-w_max, w_max]``."""
        r = self.robot
        return (min(max(float(v), r.v_min), r.v_max), min(max(float(w), -r.w_max), r.w_max))

    def step(self, v: float, w: float) -> StepResult:
        """Drive with linear speed ``v`` (m/s) and yaw rate ``w`` (rad/s) for ``dt`` seconds.

        Commands outside the robot's limits are clipped to them (see :meth:`clip_command`). pymunk
        integrates positions before it calls ``velocity_func``, so the new command is also set on
        the body before the first substep; while the robot touches a wall that is skipped (the
        contact solver must see the command first), and the new command then acts from the second
        substep on, a latency of ``dt / substeps``.
        """
        self._cmd = self.clip_command(v, w)
        sub = self.dt / self.substeps
        collided = False
        dist = 0.0
        body = self.body
        x_start, y_start = body.position
        a_start = body.angle
        touching: list = []
        body.each_arbiter(touching.append)
        if not touching:
            self._velocity_func(body, None, None, None)
        for _ in range(self.substeps):
            x0, y0 = body.position
            self.space.step(sub)
            x1, y1 = body.position
            dist += math.hypot(x1 - x0, y1 - y0)
            if not collided:
                arbiters: list = []
                body.each_arbiter(arbiters.append)
                collided = bool(arbiters)
        if collided and self._depth_from_arbiters() > MAX_PENETRATION:
            body.position, body.angle = (x_start, y_start), a_start
            body.velocity, body.angular_velocity = (0.0, 0.0), 0.0
            self.space.reindex_shapes_for_body(body)
            dist = 0.0
        return StepResult(self.pose, collided, dist)

    def scan(self, rng: np.random.Generator | None = None) -> LidarScan:
        """One lidar scan from the current pose (noise drawn from ``rng`` if given)."""
        if self.lidar is None:
            raise ValueError("this World has no lidar; pass lidar=<LidarSpec> to World()")
        return self.lidar.scan(self.caster, self.pose, rng)
