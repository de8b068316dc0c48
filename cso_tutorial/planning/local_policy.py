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
  (see :class:`Safety`); a command that fails is replaced by a shorter arc, a turn in place,
  the best safe command of a small lattice, or a stop;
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
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..world.footprint import footprint_perimeter_cells
from ..world.footprint import perimeter_points as perimeter_points  # re-exported
from ..world.robots import RobotSpec
from ..world.sim import wrap_angle
from .fmm import geodesic_distance, world_to_fractional_ij


class Status(StrEnum):
    """Status of a :class:`LocalCommand` (a ``str`` Enum: ``Status.STUCK == "stuck"``).

    Attributes:
        MOVING: Driving towards the goal.
        REACHED: The goal is within ``goal_tolerance_m``; ``v = w = 0``.
        STUCK: No progress for ``stuck_steps`` steps, or no safe motion.
        UNREACHABLE: The goal field is ``inf`` around the robot.
    """

    MOVING = "moving"
    REACHED = "reached"
    STUCK = "stuck"
    UNREACHABLE = "unreachable"


#: Status values of :class:`LocalCommand`, in declaration order.
STATUSES = tuple(Status)
#: A robot this many cells off the traversable map still reads the field at the nearest
#: traversable cell (it grazed the dilation band; the map is not a physical wall).
SNAP_CELLS = 3
#: A turn in place counts as progress when it brings the heading error to a new low by this, rad.
TURN_PROGRESS_RAD = 0.05


@dataclass(frozen=True)
class LocalPolicyConfig:
    """Tunables of :class:`LocalPolicy`.

    Attributes:
        stg_radius_m: Radius of the disc the short-term target is picked in, metres (ANS uses
            about one step length; 0.5 m is two 0.25 m local steps).
        goal_tolerance_m: The goal counts as reached within this straight-line distance, metres.
        turn_in_place_rad: Above this heading error the robot turns without driving, radians.
        safety_margin_m: Footprint inflation for the obstacle check, metres.
        stuck_steps: This many consecutive steps without progress make the status ``"stuck"``.
        progress_m: The smallest drop of the goal distance that counts as progress, metres.
        max_cells: Passed to :func:`~cso_tutorial.planning.fmm.geodesic_distance` (coarsening).
        robust_turns: Four rules for a robot wedged near a wall (closer to it than the
            traversable map allows: a depth camera sees a wall only from 0.3 m on and only
            ahead, and with either sensor the robot grazes the inflation band at wall ends and
            pillar corners). (1) Keep turning
            in place in the direction of the previous turn until the heading error is below
            ``turn_in_place_rad`` (the long way round if need be), instead of always taking the
            shorter direction: a robot whose shorter turn is blocked no longer swings back and
            forth between it and the fallback's turn the other way (the shorter direction flips
            as the error passes pi). (2) When the pure-pursuit arcs are unsafe, a turn in place
            of less than ``TURN_PROGRESS_RAD`` is no motion: the fallback lattice is tried
            instead of turning by a hair forever. (3) A turn in place is checked with the bare
            footprint (its centre does not move, so it comes no closer to an obstacle than the
            robot standing there at some heading already is); with the margin a robot at the
            edge of the band could only turn within a sector, the margin being dropped only at
            the headings where it already touches it. (4) A wedged robot, whose turn was blocked
            both ways (it reversed once and the turn is blocked again), or whose pure-pursuit
            arcs are blocked (at the edge of an obstacle's inflation band it may not come
            closer) while it turns without progress for half of ``stuck_steps``, drives the
            safe forward command that gains the most clearance, or, when no forward command is
            safe, turns in place at ``w_max`` the same way until one is (at a wall end the
            target pulls a robot back to the one heading from which it cannot drive; turning
            towards it after each escape turn would swing between two headings forever).
            False keeps the plain rules (the behaviour before these rules existed).
    """

    stg_radius_m: float = 0.5
    goal_tolerance_m: float = 0.3
    turn_in_place_rad: float = 0.6
    safety_margin_m: float = 0.02
    stuck_steps: int = 6
    progress_m: float = 0.02
    max_cells: int | None = 40_000
    robust_turns: bool = True

    def __post_init__(self) -> None:
        for name in ("stg_radius_m", "goal_tolerance_m", "turn_in_place_rad", "progress_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LocalPolicyConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.safety_margin_m < 0:
            raise ValueError(
                f"LocalPolicyConfig.safety_margin_m must be >= 0, got {self.safety_margin_m}"
            )
        if self.stuck_steps < 1:
            raise ValueError(f"LocalPolicyConfig.stuck_steps must be >= 1, got {self.stuck_steps}")


@dataclass(frozen=True)
class LocalCommand:
    """One local-policy decision.

    Attributes:
        v: Linear speed, m/s, within the robot's limits.
        w: Angular speed, rad/s, within the robot's limits.
        status: A :class:`Status`: ``"moving"``, ``"reached"`` (goal within tolerance;
            v = w = 0), ``"stuck"`` (no progress for ``stuck_steps`` steps, or no safe motion) or
            ``"unreachable"`` (the goal field is ``inf`` around the robot).
        target_xy: The short-term target in world metres (the robot's own position if none).
        distance_m: Geodesic distance from the robot to the goal, metres (``inf`` if unknown).
    """

    v: float
    w: float
    status: Status
    target_xy: tuple[float, float]
    distance_m: float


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


class LocalPolicy:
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
        r = self.config.stg_radius_m / self.resolution
        R = int(math.ceil(r))
        di, dj = np.mgrid[-R : R + 1, -R : R + 1]
        keep = (di * di + dj * dj <= r * r) & ((di != 0) | (dj != 0))
        self._disc = np.stack([di[keep], dj[keep]], axis=1)
        self._no_progress = 0
        self._best_d = np.inf
        self._best_err = np.inf
        self._turn_sign, self._turn_flips = 0.0, 0
        self._escape_sign, self._escape_turns = 0.0, 0

    # ------------------------------------------------------------------------------ field
    def set_goal(self, goal_xy: tuple[float, float], traversable: np.ndarray) -> None:
        """Set the long-term goal (world metres) and compute its distance field."""
        self.goal_xy = (float(goal_xy[0]), float(goal_xy[1]))
        self._no_progress, self._best_d, self._best_err = 0, np.inf, np.inf
        self._turn_sign, self._turn_flips = 0.0, 0
        self._escape_sign, self._escape_turns = 0.0, 0
        self.replan(traversable)

    def replan(self, traversable: np.ndarray, reset_stuck: bool = False) -> None:
        """Recompute the distance-to-goal field on a (newer) traversable map.

        Args:
            traversable: The current traversable map.
            reset_stuck: Also restart the stuck counter (after a "stuck" status: the new field
                gets ``stuck_steps`` fresh steps). Periodic replans keep counting, so that
                replanning often cannot hide a robot that goes nowhere.
        """
        if self.goal_xy is None:
            raise ValueError("LocalPolicy.replan needs a goal: call set_goal first")
        src = world_to_fractional_ij(*self.goal_xy, self.origin, self.resolution)
        trav = np.asarray(traversable, dtype=bool)
        if not self._same_field(src, trav):
            self.field = geodesic_distance(
                trav, src, self.resolution, max_cells=self.config.max_cells
            )
            self._field_from = (
                src,
                self.resolution,
                self.config.max_cells,
                trav.copy(),
                self.field,
            )
        self._best_d = np.nan  # re-baselined by the next command (field values changed)
        if reset_stuck:
            self._no_progress = 0

    def _same_field(self, src: tuple[float, float], trav: np.ndarray) -> bool:
        """True when the current field was computed for source ``src`` on a traversable map equal
        to ``trav`` (and nobody replaced it since): a replan would compute the same field."""
        if self._field_from is None:
            return False
        old_src, res, max_cells, old_trav, field = self._field_from
        return (
            field is self.field
            and old_src == src
            and res == self.resolution
            and max_cells == self.config.max_cells
            and old_trav.shape == trav.shape
            and np.array_equal(old_trav, trav)
        )

    def distance_at(self, x: float, y: float) -> float:
        """Field value at a world point (the cell it lies in), metres; ``inf`` outside."""
        if self.field is None:
            return np.inf
        i, j = self._cell(x, y)
        h, w = self.field.shape
        return float(self.field[i, j]) if 0 <= i < h and 0 <= j < w else np.inf

    def robot_distance(self, x: float, y: float, traversable: np.ndarray) -> float:
        """Goal distance of a robot at ``(x, y)``: the field at its cell or, when that cell is
        off the traversable map (the robot grazed the dilation band), at the nearest traversable
        cell within ``SNAP_CELLS`` plus the straight hop to it; metres, ``inf`` if none."""
        assert self.field is not None
        i, j = self._cell(x, y)
        h, w = self.field.shape
        if 0 <= i < h and 0 <= j < w and traversable[i, j]:
            return float(self.field[i, j])
        i0, i1 = max(i - SNAP_CELLS, 0), min(i + SNAP_CELLS + 1, h)
        j0, j1 = max(j - SNAP_CELLS, 0), min(j + SNAP_CELLS + 1, w)
        if i0 >= i1 or j0 >= j1:
            return np.inf
        win = np.where(traversable[i0:i1, j0:j1], self.field[i0:i1, j0:j1], np.inf)
        ii, jj = np.mgrid[i0:i1, j0:j1]
        hop = np.hypot(
            self.origin[0] + (jj + 0.5) * self.resolution - x,
            self.origin[1] + (ii + 0.5) * self.resolution - y,
        )
        return float(np.min(win + hop))

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return (
            int(math.floor((y - self.origin[1]) / self.resolution)),
            int(math.floor((x - self.origin[0]) / self.resolution)),
        )

    # --------------------------------------------------------------------------- targets
    def short_term_target(
        self, pose: tuple[float, float, float], traversable: np.ndarray
    ) -> tuple[float, float] | None:
        """The disc cell that decreases the goal distance most per metre of straight travel.

        Candidates are traversable cells with a finite distance and a straight line of sight
        through traversable cells (the first ``SNAP_CELLS`` cells next to the robot excepted, so
        that a robot that grazed the dilation band finds its way back). Returns world ``(x, y)``,
        or None when no candidate decreases the distance.

        Three steps: the candidate cells of the disc (:meth:`_disc_candidates`), their line of
        sight from the robot (:meth:`_visible`), and the best score (:meth:`_best_target`).
        """
        assert self.field is not None
        x, y = pose[0], pose[1]
        d_robot = self.robot_distance(x, y, traversable)
        if not np.isfinite(d_robot):
            return None
        cells, d = self._disc_candidates(x, y, traversable)
        if len(cells) == 0:
            return None
        cx = self.origin[0] + (cells[:, 1] + 0.5) * self.resolution
        cy = self.origin[1] + (cells[:, 0] + 0.5) * self.resolution
        dist = np.hypot(cx - x, cy - y)
        visible = self._visible(x, y, cx, cy, dist, traversable)
        score = np.where(visible, (d_robot - d) / np.maximum(dist, 1e-9), -np.inf)
        k = self._best_target(score, dist)
        if k is None:
            return None
        return float(cx[k]), float(cy[k])

    def _disc_candidates(
        self, x: float, y: float, traversable: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The disc cells around the robot at ``(x, y)`` (metres) inside the grid, traversable
        and with a finite field value: ``(K, 2)`` cells ``(i, j)`` and their ``(K,)`` goal
        distances, metres."""
        ri, rj = self._cell(x, y)
        h, w = self.field.shape
        cells = self._disc + (ri, rj)
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        cells = cells[inside]
        d = self.field[cells[:, 0], cells[:, 1]]
        ok = np.isfinite(d) & traversable[cells[:, 0], cells[:, 1]]
        return cells[ok], d[ok]

    def _visible(
        self,
        x: float,
        y: float,
        cx: np.ndarray,
        cy: np.ndarray,
        dist: np.ndarray,
        traversable: np.ndarray,
    ) -> np.ndarray:
        """``(K,)`` bool: the straight segment from the robot ``(x, y)`` to each candidate centre
        ``(cx, cy)`` (metres, ``dist`` long) crosses only traversable cells, sampled every half
        cell; samples within ``SNAP_CELLS`` cells of the robot are exempt."""
        h, w = self.field.shape
        n = max(2, int(math.ceil(self.config.stg_radius_m / (0.5 * self.resolution))))
        t = np.linspace(0.0, 1.0, n)[None, :]
        si = np.floor((y + t * (cy - y)[:, None] - self.origin[1]) / self.resolution)
        sj = np.floor((x + t * (cx - x)[:, None] - self.origin[0]) / self.resolution)
        si = np.clip(si.astype(np.int64), 0, h - 1)
        sj = np.clip(sj.astype(np.int64), 0, w - 1)
        near = t * dist[:, None] <= SNAP_CELLS * self.resolution
        return (traversable[si, sj] | near).all(axis=1)

    def _best_target(self, score: np.ndarray, dist: np.ndarray) -> int | None:
        """Index of the best-scoring candidate (metres of goal distance gained per metre of
        travel), or None when none gains anything."""
        # Prefer targets at least half the disc away: a cell next to the robot has as good a
        # ratio but makes it turn on the spot for a few centimetres of progress.
        far = dist >= 0.5 * self.config.stg_radius_m
        if (score[far] > 0).any():
            score = np.where(far, score, -np.inf)
        k = int(np.argmax(score))
        if score[k] <= 0:
            return None
        return k

    # -------------------------------------------------------------------------- commands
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

    def _aim(
        self,
        target: tuple[float, float],
        x: float,
        y: float,
        d_robot: float,
        traversable: np.ndarray,
    ) -> tuple[float, float]:
        """The point to steer at, metres: the goal itself when it lies in the disc, is still
        traversable and ``d_robot`` (the robot's goal distance, metres) says it is in sight;
        else the short-term ``target``."""
        cfg = self.config
        gx, gy = self.goal_xy
        gi, gj = self._cell(gx, gy)
        h, w_ = traversable.shape
        goal_ok = 0 <= gi < h and 0 <= gj < w_ and bool(traversable[gi, gj])
        if (
            goal_ok
            and math.hypot(gx - x, gy - y) <= cfg.stg_radius_m
            and d_robot <= cfg.stg_radius_m * 1.2
        ):
            return gx, gy
        return target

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
        ``candidates``: True when turning cannot help (rule 4 of :class:`LocalPolicyConfig`).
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
        """The way out for a wedged robot (rule 4 of :class:`LocalPolicyConfig`).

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

    def __init__(self, policy: LocalPolicy, pose, occupied: np.ndarray) -> None:
        self.p, self.pose, self.occupied = policy, tuple(float(a) for a in pose), occupied
        res, org = policy.resolution, policy.origin
        reach = policy.robot.v_max * policy.dt + policy.inflation_m + 2 * res
        i0, j0 = policy._cell(self.pose[0] - reach, self.pose[1] - reach)
        i1, j1 = policy._cell(self.pose[0] + reach, self.pose[1] + reach)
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
        p = self.p
        reach = max(abs(v) * p.dt, abs(w) * p.dt * p.robot.radius)
        n = max(2, int(math.ceil(reach / (0.5 * p.resolution))))
        poses = arc_poses(self.pose, v, w, p.dt, n)
        margin = 0.0 if (v == 0.0 and self.bare_turns) else self.margin
        if footprint_hits(poses, self.occupied, p.resolution, p.origin, p.robot, margin):
            return False
        return bool(self.clearance(poses).min() >= self.floor)
