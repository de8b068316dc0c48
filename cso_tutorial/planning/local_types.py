"""What the local policy (:mod:`cso_tutorial.planning.local_policy`) is tuned by and what it
answers: :class:`LocalPolicyConfig`, :class:`LocalCommand` and its :class:`Status`, and the two
constants its rules share."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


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
    """Tunables of :class:`~cso_tutorial.planning.local_policy.LocalPolicy`.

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
