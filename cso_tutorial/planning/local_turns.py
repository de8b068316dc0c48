"""The local policy's robust turns (rules 1, 2 and 4 of
:attr:`~cso_tutorial.planning.local_types.LocalPolicyConfig.robust_turns`): keep a turn in place
going the way it started, find that a robot is wedged, drive it clear, and turn to look at a
point for a forward camera (:meth:`RobustTurns.look_command`).

:class:`RobustTurns` is a part of :class:`~cso_tutorial.planning.local_policy.LocalPolicy` (one
of its bases), which sets the attributes it reads (the robot, ``dt``, the tunables, the turn and
escape memories and the progress counter).
"""

from __future__ import annotations

import math

import numpy as np

from ..world.sim import wrap_angle
from .local_safety import Safety, arc_poses
from .local_types import LocalCommand, Status


class RobustTurns:
    """Turns in place and escapes of a :class:`~cso_tutorial.planning.local_policy.LocalPolicy`."""

    def _committed_error(self, err: float) -> float:
        """The heading error (radians) to turn by: ``err`` itself, or with ``robust_turns``
        during a turn in place the same angle measured the way the robot is already turning
        (``err`` -/+ 2 pi, beyond pi in magnitude)."""
        if (
            self.config.robust_turns
            and self._turn_sign != 0.0
            and abs(err) > self.config.turn_in_place_rad
            and math.copysign(1.0, err) != self._turn_sign
        ):
            return err + self._turn_sign * 2.0 * math.pi
        return err

    def _commit_turn(self, err: float, v: float, w: float) -> None:
        """Remember the direction of a turn in place towards a target ``err`` radians off
        (``robust_turns``); a drive, a stop or a small error ends the commitment."""
        if not self.config.robust_turns:
            return
        turning = v == 0.0 and w != 0.0 and abs(err) > self.config.turn_in_place_rad
        if not turning:
            self._turn_sign, self._turn_flips = 0.0, 0
            return
        sign = math.copysign(1.0, w)
        if self._turn_sign != 0.0 and sign != self._turn_sign:
            self._turn_flips += 1
        self._turn_sign = sign

    def _wedged(self, err: float, safety: Safety, candidates: list[tuple[float, float]]) -> bool:
        """With ``robust_turns``, after a turn in place or a stop was chosen among
        ``candidates``: True when turning cannot help (rule 4 of
        :class:`~cso_tutorial.planning.local_types.LocalPolicyConfig`).
        Either the turn was blocked both ways (it reversed once and its first candidate is
        blocked again), or the pure-pursuit arcs were blocked (a safe one would have been
        chosen) and the robot has made no progress for half of ``stuck_steps`` (at least 2)."""
        cfg = self.config
        if not cfg.robust_turns:
            return False
        tip = cfg.turn_in_place_rad
        if self._turn_flips > 0 and abs(err) > tip and not safety.ok(*candidates[0]):
            return True
        arcs_blocked = any(v > 0.0 for v, _ in candidates)
        return arcs_blocked and self._no_progress >= max(2, cfg.stuck_steps // 2)

    def _escape(self, pose, safety: Safety, default: tuple[float, float]) -> tuple[float, float]:
        """The way out for a wedged robot (rule 4 of
        :class:`~cso_tutorial.planning.local_types.LocalPolicyConfig`).

        The safe forward command of the fallback lattice whose end pose has the most clearance
        from the known obstacles, if there is one. Else a turn in place at ``w_max``, the same
        way until a forward command is safe (the direction :meth:`_escape_direction` finds the
        shorter way to one; a robot that turned back towards its target after each escape turn
        would swing between two headings forever); ``default`` when no turn is safe either or a
        whole revolution found no way out.
        """
        r = self.robot
        best, best_c = None, -np.inf
        for v, w in self._forward_lattice():
            if not safety.ok(v, w):
                continue
            c = float(safety.clearance(arc_poses(pose, v, w, self.dt, 1))[0])
            if c > best_c:
                best, best_c = (v, w), c
        if best is not None:
            self._escape_sign, self._escape_turns = 0.0, 0
            return best
        if self._escape_turns >= math.ceil(2.0 * math.pi / (r.w_max * self.dt)):
            self._escape_sign, self._escape_turns = 0.0, 0
            return default
        if self._escape_sign == 0.0:
            self._escape_sign = self._escape_direction(pose, safety)
        for sign in (self._escape_sign, -self._escape_sign):
            if safety.ok(0.0, sign * r.w_max):
                self._escape_sign = sign
                self._escape_turns += 1
                return 0.0, sign * r.w_max
        self._escape_sign, self._escape_turns = 0.0, 0
        return default

    def _forward_lattice(self) -> list[tuple[float, float]]:
        """The forward commands of the fallback lattice, ``(v, w)`` with ``v > 0``."""
        r = self.robot
        cmds = [
            (max(r.v_min, fv * r.v_max), fw * r.w_max)
            for fv in (1.0, 0.5, 0.25)
            for fw in (0.0, 0.5, -0.5, 1.0, -1.0)
        ]
        return [(v, w) for v, w in cmds if v > 0.0]

    def _escape_direction(self, pose, safety: Safety) -> float:
        """+1 (counter-clockwise) or -1: the turn in place that reaches, in fewer steps of
        ``w_max * dt``, a heading from which a forward command is safe (+1 when neither does
        within half a revolution)."""
        r = self.robot
        x, y, th = pose
        for k in range(1, math.ceil(math.pi / (r.w_max * self.dt)) + 1):
            for sign in (1.0, -1.0):
                turned = safety.turned(th + sign * k * r.w_max * self.dt)
                if any(turned.ok(v, w) for v, w in self._forward_lattice()):
                    return sign
        return 1.0

    def look_command(
        self,
        pose: tuple[float, float, float],
        point_xy: tuple[float, float],
        occupied: np.ndarray,
    ) -> LocalCommand:
        """A turn in place towards a world point, to bring it into a forward sensor's view.

        The shorter direction first (or, with ``robust_turns``, the direction the robot is
        already turning in), then the other one; each turn at most ``w_max`` and checked
        against the known obstacles like every command.

        Args:
            pose: Robot pose ``(x, y, theta)``, metres and radians.
            point_xy: The point to face, world metres.
            occupied: ``(H, W)`` bool, known obstacles.

        Returns:
            ``(0, w)`` with :attr:`Status.MOVING`, or ``(0, 0)`` with :attr:`Status.STUCK` when
            neither turn is safe; ``target_xy`` is the point, ``distance_m`` the goal distance
            at the robot's cell (``inf`` without a goal).
        """
        x, y, th = (float(a) for a in pose)
        err = float(wrap_angle(math.atan2(point_xy[1] - y, point_xy[0] - x) - th))
        first = self._committed_error(err) if abs(err) > 1e-9 else err
        other = first - math.copysign(2.0 * math.pi, first)
        safety = Safety(self, pose, occupied)
        r = self.robot
        d = self.distance_at(x, y)
        point = (float(point_xy[0]), float(point_xy[1]))
        for e in (first, other):
            w = float(np.clip(e / self.dt, -r.w_max, r.w_max))
            if w != 0.0 and safety.ok(0.0, w):
                if self.config.robust_turns:
                    self._turn_sign = math.copysign(1.0, w)
                return LocalCommand(0.0, w, Status.MOVING, point, d)
        return LocalCommand(0.0, 0.0, Status.STUCK, point, d)
