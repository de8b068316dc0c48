"""The local policy: follow a geodesic distance-to-goal field with ``(v, w)`` commands.

As in Active Neural SLAM (Chaplot et al., 2020, ``fmm_planner.get_short_term_goal``), the robot
does not track a whole path. At every local step it looks at the cells ``c`` in a small disc of
radius ``stg_radius_m`` around itself and picks the **short-term target** that decreases the
distance to the goal most per unit of travel::

    c* = argmax_c (D(robot) - D(c)) / |c - robot|,

among traversable cells it can see in a straight line (through traversable cells). It then turns
in place towards ``c*`` (heading error above ``turn_in_place_rad``) or drives the pure-pursuit
arc through it (curvature ``2 sin(err) / L``), within the robot's speed limits. Two safety nets:

* **never into known obstacles**: before a command is returned, the robot footprint (inflated by
  ``safety_margin_m``) is swept along the arc the command would drive for ``dt`` and checked
  against the occupied cells, and the centre must keep the clearance that lets it turn in place
  (see :class:`~cso_tutorial.planning.local_safety.Safety`); a command that fails is replaced
  by a shorter arc, a turn in place, the best safe command of a small lattice, or a stop;
* **stuck detection**: after ``stuck_steps`` steps without progress (the distance to the goal not
  falling by ``progress_m`` and no turn closing the heading error) the status is ``"stuck"``,
  and the caller replans (recomputes the field on the newer map) or gives up on the goal.

One call of :meth:`LocalPolicy.command` runs these named steps, in order: check whether the goal
is reached or unreachable (:meth:`~LocalPolicy._goal_check`), pick the short-term target
(:meth:`~LocalPolicy.short_term_target`), aim at it (:meth:`~LocalPolicy._aim`), propose the
pure-pursuit commands (:meth:`~LocalPolicy._candidates`), keep the first safe one
(:meth:`~LocalPolicy._first_safe`), and update the progress counter that decides between
:attr:`Status.MOVING` and :attr:`Status.STUCK` (:meth:`~LocalPolicy._track_progress`).

With ``LocalPolicyConfig.robust_turns`` (the default) turns in place keep their direction and
a wedged robot drives clear first (:meth:`~LocalPolicy._wedged`,
:meth:`~LocalPolicy._escape`). :meth:`LocalPolicy.look_command` turns in place towards a point,
for a forward camera that must look before it can map.

The parts live in their own modules: the tunables and the answer (:mod:`.local_types`), the
obstacle check (:mod:`.local_safety`), the distance field (:mod:`.local_field`), the short-term
target (:mod:`.local_targets`) and the robust turns (:mod:`.local_turns`); :class:`LocalPolicy`
(here) joins them and runs :meth:`~LocalPolicy.command`'s steps.
"""

from __future__ import annotations

import math

import numpy as np

from ..world.footprint import footprint_perimeter_cells as footprint_perimeter_cells  # re-exported
from ..world.footprint import perimeter_points as perimeter_points  # re-exported
from ..world.robots import RobotSpec
from ..world.sim import wrap_angle
from .local_field import GoalField
from .local_safety import Safety as Safety  # re-exported
from .local_safety import arc_poses
from .local_safety import footprint_hits as footprint_hits  # re-exported
from .local_targets import TargetPicker, disc_offsets
from .local_turns import RobustTurns
from .local_types import SNAP_CELLS as SNAP_CELLS  # re-exported
from .local_types import STATUSES as STATUSES  # re-exported
from .local_types import TURN_PROGRESS_RAD, LocalCommand, LocalPolicyConfig, Status


class LocalPolicy(GoalField, TargetPicker, RobustTurns):
    """Drives a robot to a goal cell along an FMM distance-to-goal field.

    Args:
        robot: Speed limits and footprint.
        dt: Seconds each command is held (one local step).
        resolution: Grid cell size in metres.
        origin: World ``(x, y)`` of the grid's cell ``(0, 0)`` lower-left corner, metres.
        config: Tunables, see :class:`LocalPolicyConfig`.

    Use :meth:`set_goal` once per long-term goal, :meth:`command` every local step, and
    :meth:`replan` when the map changed (or the status is :attr:`Status.STUCK`).
    """

    def __init__(
        self,
        robot: RobotSpec,
        dt: float,
        resolution: float,
        origin: tuple[float, float],
        config: LocalPolicyConfig | None = None,
    ) -> None:
        if dt <= 0:
            raise ValueError(f"dt must be > 0 seconds, got {dt}")
        self.robot = robot
        self.dt = float(dt)
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.config = config or LocalPolicyConfig()
        self.goal_xy: tuple[float, float] | None = None
        self.field: np.ndarray | None = None
        # What the current field was computed from: (source, traversable copy, field). A replan
        # on the same map towards the same goal keeps the field (FMM is a function of both).
        self._field_from: tuple | None = None
        self._disc = disc_offsets(self.config.stg_radius_m / self.resolution)
        self._no_progress = 0
        self._best_d = np.inf
        self._best_err = np.inf
        self._turn_sign, self._turn_flips = 0.0, 0
        self._escape_sign, self._escape_turns = 0.0, 0

    def set_goal(self, goal_xy: tuple[float, float], traversable: np.ndarray) -> None:
        """Set the long-term goal (world metres) and compute its distance field."""
        self.goal_xy = (float(goal_xy[0]), float(goal_xy[1]))
        self._no_progress, self._best_d, self._best_err = 0, np.inf, np.inf
        self._turn_sign, self._turn_flips = 0.0, 0
        self._escape_sign, self._escape_turns = 0.0, 0
        self.replan(traversable)

    def command(
        self,
        pose: tuple[float, float, float],
        traversable: np.ndarray,
        occupied: np.ndarray,
    ) -> LocalCommand:
        """The ``(v, w)`` for the next ``dt`` seconds from ``pose`` (x, y, theta).

        Args:
            pose: Robot pose, metres and radians.
            traversable: ``(H, W)`` bool, where the robot centre may go (targets).
            occupied: ``(H, W)`` bool, known obstacles (the footprint must never touch them).
        """
        if self.field is None or self.goal_xy is None:
            raise ValueError("LocalPolicy.command needs a goal: call set_goal first")
        x, y, th = pose
        d_robot = self.robot_distance(x, y, traversable)
        done = self._goal_check(x, y, d_robot)
        if done is not None:
            return done
        target = self.short_term_target(pose, traversable)
        safety = Safety(self, pose, occupied)
        if target is None:
            v, w = self._fallback(pose, safety, traversable)
            self._no_progress += 1
            return LocalCommand(v, w, self._moving_or_stuck(v, w), (x, y), d_robot)
        tx, ty = self._aim(target, x, y, d_robot, traversable)
        err = float(wrap_angle(math.atan2(ty - y, tx - x) - th))
        turn_err = self._committed_error(err)
        candidates = self._candidates(x, y, tx, ty, turn_err)
        if self._escape_sign != 0.0:
            v, w = self._escape(pose, safety, (0.0, 0.0))
        else:
            v, w = self._first_safe(candidates, pose, safety, traversable)
            if v == 0.0 and self._wedged(err, safety, candidates):
                v, w = self._escape(pose, safety, (v, w))
        self._commit_turn(err, v, w)
        self._track_progress(d_robot, err, v, w)
        return LocalCommand(v, w, self._moving_or_stuck(v, w), (tx, ty), d_robot)

    def _goal_check(self, x: float, y: float, d_robot: float) -> LocalCommand | None:
        """The stop command when the goal is reached (straight-line distance within
        ``goal_tolerance_m``) or unreachable (``d_robot``, metres, is not finite); else None."""
        gx, gy = self.goal_xy
        if math.hypot(gx - x, gy - y) <= self.config.goal_tolerance_m:
            return LocalCommand(0.0, 0.0, Status.REACHED, (x, y), d_robot)
        if not np.isfinite(d_robot):
            return LocalCommand(0.0, 0.0, Status.UNREACHABLE, (x, y), d_robot)
        return None

    def _candidates(
        self, x: float, y: float, tx: float, ty: float, err: float
    ) -> list[tuple[float, float]]:
        """``(v, w)`` commands to try in order (m/s, rad/s), for a robot at ``(x, y)`` heading
        ``err`` radians off the aim point ``(tx, ty)``: a turn in place above
        ``turn_in_place_rad``; else the pure-pursuit arc, the same arc at half speed, then the
        turn."""
        r = self.robot
        turn = (0.0, float(np.clip(err / self.dt, -r.w_max, r.w_max)))
        if abs(err) > self.config.turn_in_place_rad:
            return [turn]
        turns = [turn]
        if self.config.robust_turns and abs(err) < TURN_PROGRESS_RAD:
            turns = []  # a hair's turn changes nothing: the fallback lattice instead
        # Pure pursuit: the arc through the target has curvature 2 sin(err) / L.
        dist = math.hypot(tx - x, ty - y)
        v = min(r.v_max, dist / self.dt)
        w = 2.0 * v * math.sin(err) / max(dist, 1e-9)
        if abs(w) > r.w_max:
            v, w = v * r.w_max / abs(w), math.copysign(r.w_max, w)
        v = max(r.v_min, v)
        return [(v, w), (0.5 * v, 0.5 * w), *turns]

    def _first_safe(
        self,
        candidates: list[tuple[float, float]],
        pose: tuple[float, float, float],
        safety: Safety,
        traversable: np.ndarray,
    ) -> tuple[float, float]:
        """The first safe command of ``candidates``; if none is, :meth:`_fallback`'s."""
        for v, w in candidates:
            if safety.ok(v, w):
                return v, w
        return self._fallback(pose, safety, traversable)

    def _track_progress(self, d_robot: float, err: float, v: float, w: float) -> None:
        """Update the no-progress counter after choosing ``(v, w)`` at goal distance
        ``d_robot`` (metres) and heading error ``err`` (radians).

        Progress is a new best goal distance, or (turning in place) a new best heading error
        towards the current target; oscillating turns make neither and end up "stuck". The
        first command after a replan only re-baselines the best distance.
        """
        cfg = self.config
        if np.isnan(self._best_d):
            self._best_d = d_robot
            self._no_progress += 1
        elif d_robot < self._best_d - cfg.progress_m:
            self._best_d, self._best_err, self._no_progress = d_robot, abs(err), 0
        elif v == 0.0 and w != 0.0 and abs(err) < self._best_err - TURN_PROGRESS_RAD:
            self._best_err, self._no_progress = abs(err), 0
        else:
            self._no_progress += 1

    def _moving_or_stuck(self, v: float, w: float) -> Status:
        """:attr:`Status.STUCK` after ``stuck_steps`` steps without progress or when no motion
        is left (``v = w = 0``); else :attr:`Status.MOVING`."""
        stuck = self._no_progress >= self.config.stuck_steps or (v == 0.0 and w == 0.0)
        return Status.STUCK if stuck else Status.MOVING

    def _fallback(self, pose, safety: Safety, traversable: np.ndarray) -> tuple[float, float]:
        """Among a small lattice of safe commands, the one whose end pose is nearest the goal
        (a one-step dynamic window); ``(0, 0)`` when none is safe."""
        r = self.robot
        best, best_d = (0.0, 0.0), np.inf
        for fv in (1.0, 0.5, 0.25, 0.0):
            for fw in (0.0, 0.5, -0.5, 1.0, -1.0):
                v, w = max(r.v_min, fv * r.v_max), fw * r.w_max
                if (v == 0.0 and w == 0.0) or not safety.ok(v, w):
                    continue
                end = arc_poses(pose, v, w, self.dt, 1)[0]
                d = self.robot_distance(end[0], end[1], traversable)
                if d < best_d or best == (0.0, 0.0):
                    best, best_d = (v, w), d
        return best

    @property
    def inflation_m(self) -> float:
        """Obstacle dilation for the traversable map that lets the robot turn in place anywhere
        on it: circumscribed radius plus the safety margin, metres."""
        return self.robot.radius + self.config.safety_margin_m
