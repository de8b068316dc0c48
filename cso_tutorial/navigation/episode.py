"""What a navigation episode is and how it ends: the drawn :class:`Episode`, the step's
:class:`Outcome`, and the two distances that decide the outcome.

A step is a collision when any beam is shorter than ``COLLISION_RANGE`` (or the footprint touches
an obstacle), a success when the robot centre is within ``GOAL_RADIUS`` of the goal;
:meth:`~cso_tutorial.navigation.base.ShortRangeNavBase.judge` applies the rules in that order.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

#: Any beam shorter than this (metres) is a collision (the short-range paper, section III.A).
COLLISION_RANGE = 0.25
#: The goal is reached when the robot centre is closer than this (metres).
GOAL_RADIUS = 0.40


class Outcome(Enum):
    """How a step leaves the episode: still running, or one of the four ways it ends.

    ``SUCCESS``, ``COLLISION`` and ``OUT_OF_RANGE`` terminate the episode; ``TIMEOUT`` truncates
    it (the step limit). A collision takes precedence over reaching the goal in the same step.
    """

    RUNNING = "running"
    SUCCESS = "success"
    COLLISION = "collision"
    OUT_OF_RANGE = "out_of_range"
    TIMEOUT = "timeout"

    @property
    def terminated(self) -> bool:
        """True for the outcomes that end the task itself (gymnasium's ``terminated``)."""
        return self in (Outcome.SUCCESS, Outcome.COLLISION, Outcome.OUT_OF_RANGE)

    @property
    def truncated(self) -> bool:
        """True when the step limit cut the episode short (gymnasium's ``truncated``)."""
        return self is Outcome.TIMEOUT


@dataclass(frozen=True, eq=False)
class Episode:
    """What an episode sampler draws; the robot already stands at ``pose`` in its world.

    Attributes:
        layout: Index of the layout (world) in the env's pool.
        pose: Start pose ``(x, y, theta)``, metres and radians.
        goal: Goal ``(x, y)``, metres.
        geodesic: Geodesic start-goal distance, metres (``info["geodesic_distance"]``).
        ranges: ``(61,)`` lidar ranges at the start pose in metres; None without a lidar.
    """

    layout: int
    pose: tuple[float, float, float]
    goal: tuple[float, float]
    geodesic: float
    ranges: np.ndarray | None = None
