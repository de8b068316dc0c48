"""Short-range navigation environments of the short-range paper on the pymunk world, gym style.

This module gathers their public names; the code lives in one module per idea:

* :mod:`~cso_tutorial.navigation.actions`: ``DT``, :func:`check_action`,
  :func:`denormalise_action`, :func:`normalise_command`.
* :mod:`~cso_tutorial.navigation.episode`: ``COLLISION_RANGE``, ``GOAL_RADIUS``,
  :class:`Outcome`, :class:`Episode`.
* :mod:`~cso_tutorial.navigation.goal_observation`: ``R_MAX``, ``R_SCALE``,
  :func:`goal_range_bearing`, :func:`~cso_tutorial.navigation.goal_observation.polar_observation`.
* :mod:`~cso_tutorial.navigation.base`: :class:`ShortRangeNavBase`, ``REWARD_MODES``,
  ``PROGRESS_WEIGHT``.
* :mod:`~cso_tutorial.navigation.hospital_episodes`: :func:`hospital_layout`,
  ``MAX_GOAL_DISTANCE``, :func:`check_goal_distance`, the start/goal draw.
* :mod:`~cso_tutorial.navigation.complex_env`: :class:`ShortRangeNavEnv`, :func:`reset_cost_ms`.
* :mod:`~cso_tutorial.navigation.simple_env`: :class:`ShortRangeNavSimpleEnv`, :func:`empty_room`.

One base class, :class:`ShortRangeNavBase`, holds what both tasks share: the action, the step
(drive, sense, judge the outcome, reward) and the reset (sample an episode, place the robot).
Two thin subclasses fill in its hooks (the world, the episode sampler, the observation, the
out-of-range rule):

* ``cso_tutorial/ShortRangeNav-v0`` (:class:`ShortRangeNavEnv`): the paper's standard task in
  generated hospital layouts (:mod:`cso_tutorial.navigation.hospital`): goal polar coordinates
  plus 61 lidar ranges.
* ``cso_tutorial/ShortRangeNavSimple-v0`` (:class:`ShortRangeNavSimpleEnv`): the paper's
  simplified task (section III.C.2): an empty room, the goal about 3 m away (our reading: the
  paper says "3 meters away from the obstacle"), only the goal in the observation.

How an episode ends is an :class:`Outcome`, reported in ``info["outcome"]`` beside the boolean keys
the evaluator reads (``success``, ``collision``, ``out_of_range``).

Speed: the layouts are a fixed pool generated lazily (once per process, cached) and each env keeps
one :class:`~cso_tutorial.world.World` per layout, so ``reset`` only samples poses and moves the
robot. ``benchmarks/bench_nav.py`` prints steps per second.

Opt-in options, off by default (today's behaviour, bit for bit):

* ``layout_split="train"`` (or ``"validation"``, ``"test"``): procedural layouts from the
  disjoint seed ranges of :mod:`~cso_tutorial.navigation.layouts` instead of the fixed pool, which
  a policy can memorise; generated when an episode first needs them, a few kept per env.
* ``shaping_weight > 0``: potential-based shaping of the sparse reward with minus the geodesic
  distance to the goal (:mod:`~cso_tutorial.navigation.shaping`), optionally annealed to zero.
* ``guide="map"`` or ``"map_route"`` (complex env): the observation's goal distance and bearing
  are those of a waypoint that Fast Marching plans on the robot's own lidar map
  (:mod:`~cso_tutorial.navigation.guide`), the global planner in front of the paper's local one;
  ``"map_route"`` replans only when a new mark lies near the planned route (a third of the plans).
"""

from .actions import DT, check_action, denormalise_action, normalise_command
from .base import PROGRESS_WEIGHT, REWARD_MODES, ShortRangeNavBase
from .complex_env import ShortRangeNavEnv, reset_cost_ms
from .episode import COLLISION_RANGE, GOAL_RADIUS, Episode, Outcome
from .goal_observation import R_MAX, R_SCALE, goal_range_bearing
from .hospital_episodes import MAX_GOAL_DISTANCE, check_goal_distance, hospital_layout
from .simple_env import ShortRangeNavSimpleEnv, empty_room

__all__ = [
    "COLLISION_RANGE",
    "DT",
    "GOAL_RADIUS",
    "MAX_GOAL_DISTANCE",
    "PROGRESS_WEIGHT",
    "REWARD_MODES",
    "R_MAX",
    "R_SCALE",
    "Episode",
    "Outcome",
    "ShortRangeNavBase",
    "ShortRangeNavEnv",
    "ShortRangeNavSimpleEnv",
    "check_action",
    "check_goal_distance",
    "denormalise_action",
    "empty_room",
    "goal_range_bearing",
    "hospital_layout",
    "normalise_command",
    "reset_cost_ms",
]
