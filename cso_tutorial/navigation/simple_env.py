"""The paper's simplified task, ``cso_tutorial/ShortRangeNavSimple-v0``:
:class:`ShortRangeNavSimpleEnv`.

The short-range paper, section III.C.2: an empty room (:func:`empty_room`), the goal about 3 m
away (our reading: the paper says "3 meters away from the obstacle"), only the goal in the
observation; the step and reset are :class:`~cso_tutorial.navigation.base.ShortRangeNavBase`'s.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from gymnasium import spaces

from ..world.floorplan import OCCUPIED, FloorPlan
from ..world.robots import PIONEER_3AT
from ..world.sim import World
from .actions import DT
from .base import ShortRangeNavBase
from .episode import Episode
from .goal_observation import R_MAX, R_SCALE


@lru_cache(maxsize=4)
def empty_room(size_m: float = 20.0) -> FloorPlan:
    """A square room ``size_m`` wide with 0.1 m walls and nothing inside (5 cm cells)."""
    n = int(round(size_m / 0.05))
    grid = np.zeros((n, n), dtype=np.int8)
    grid[:2, :] = grid[-2:, :] = grid[:, :2] = grid[:, -2:] = OCCUPIED
    return FloorPlan(grid, 0.05, (0.0, 0.0), name=f"empty-{size_m:g}m")


class ShortRangeNavSimpleEnv(ShortRangeNavBase):
    """The paper's simplified task: reach a goal about 3 m away (our reading of the paper's "3
    meters away from the obstacle") in an empty room, goal-only input.

    ## Description

    The short-range paper, section III.C.2: before adding the lidar the authors checked the reward
    on a task without obstacles. A 20 x 20 m empty room; the robot starts 2.5-3.5 m from the goal
    and sees only the goal.

    ## Action Space

    As :class:`ShortRangeNavEnv`: ``Box(-1, 1, (2,), float32)`` de-normalised to v in [0, 1] m/s,
    w in [-1, 1] rad/s, held for 0.1 s; an action that is not two finite numbers raises
    ``ValueError`` before the env changes.

    ## Observation Space

    ``Box(float32, (2,))``: index 0 the goal distance r / 10 (r in metres, bounds [0, 6]), index 1
    the goal bearing theta / pi (theta in radians in the robot frame, bounds [-1, 1]).

    ## Rewards

    ``"sparse"`` (default, the paper's simplified reward): +1 when the goal is reached, 0
    otherwise (no collision is possible: the walls are farther than the range limit).
    ``"shaped"``: plus ``0.1 * (d_{t-1} - d_t)`` per step, d in metres. Potential-based shaping
    (``shaping_weight > 0``) as :class:`ShortRangeNavEnv`, ``Phi`` minus the straight distance
    to the goal (the geodesic one in an empty room).

    ## Starting State

    Goal uniform in the central 4 x 4 m square; start at distance ``U(2.5, 3.5)`` m from it in a
    uniform direction; heading uniform in [-pi, pi). All from ``self.np_random``.

    ## Episode End

    Terminated: the goal is reached (within 0.40 m), or the robot is more than 3.5 m farther from
    the goal than at the start (``info["out_of_range"]``). Truncated: ``max_episode_steps``
    (default 1000, the paper's value) steps. ``info`` has the keys of :class:`ShortRangeNavEnv`
    (``min_range`` is infinite: no lidar).

    ## Arguments

    ``render_mode``, ``reward_mode``, ``max_episode_steps``, ``shaping_weight``,
    ``shaping_gamma`` and ``shaping_anneal_steps`` as :class:`ShortRangeNavEnv`.

    ## Version History

    * v0: initial version.
    """

    #: Episode ends when the robot is this much farther from the goal than at the start, metres.
    RANGE_MARGIN = 3.5

    def __init__(
        self,
        render_mode: str | None = None,
        reward_mode: str = "sparse",
        max_episode_steps: int = 1000,
        *,
        shaping_weight: float = 0.0,
        shaping_gamma: float = 0.99,
        shaping_anneal_steps: int | None = None,
    ) -> None:
        super().__init__(
            render_mode,
            reward_mode,
            max_episode_steps,
            shaping_weight=shaping_weight,
            shaping_gamma=shaping_gamma,
            shaping_anneal_steps=shaping_anneal_steps,
        )
        self.observation_space = spaces.Box(
            np.array([0.0, -1.0], np.float32),
            np.array([R_MAX / R_SCALE, 1.0], np.float32),
            dtype=np.float32,
        )

    def _make_world(self, k: int) -> World:
        return World(empty_room(), PIONEER_3AT, None, dt=DT)

    def _observe(self, pose: tuple[float, float, float]) -> np.ndarray:
        return self._goal_observation(pose, 2)

    def _sample_episode(self) -> Episode:
        rng = self.np_random
        c = 0.5 * empty_room().width_m
        gx, gy = (float(v) for v in c + rng.uniform(-2.0, 2.0, size=2))
        d = rng.uniform(2.5, 3.5)
        a = rng.uniform(-math.pi, math.pi)
        th = float(rng.uniform(-math.pi, math.pi))
        pose = (gx + d * math.cos(a), gy + d * math.sin(a), th)
        self._world(0).reset(pose)
        return Episode(0, pose, (gx, gy), d)

    def _out_of_range(self) -> bool:
        return self._dist > self._start_dist + self.RANGE_MARGIN
