"""The paper's standard task, ``cso_tutorial/ShortRangeNav-v0``: :class:`ShortRangeNavEnv`.

Generated hospital layouts (:mod:`~cso_tutorial.navigation.hospital`), goal polar coordinates
plus 61 lidar ranges; the step and reset are :class:`~cso_tutorial.navigation.base.
ShortRangeNavBase`'s, the episode draw is :mod:`~cso_tutorial.navigation.hospital_episodes`'.

The layouts are a fixed pool generated lazily (once per process, cached), or with
``layout_split`` procedural layouts from the disjoint seed ranges of
:mod:`~cso_tutorial.navigation.layouts`, which a policy cannot memorise. With ``guide="map"`` or
``"map_route"`` the observation's goal distance and bearing are those of a waypoint that Fast
Marching plans on the robot's own lidar map (:mod:`~cso_tutorial.navigation.guide`), the global
planner in front of the paper's local one. :func:`reset_cost_ms` times a reset
(``benchmarks/bench_nav.py`` prints steps per second).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from typing import Any

import numpy as np
from gymnasium import spaces

from ..world.floorplan import FloorPlan
from ..world.robots import PIONEER_3AT, PIONEER_LIDAR
from ..world.sim import World
from .actions import DT
from .base import ShortRangeNavBase
from .episode import Episode
from .goal_observation import R_MAX, R_SCALE
from .guide import GUIDE_SETTINGS, MapGuide, check_guide
from .hospital import NavMasks, generate_hospital, nav_masks
from .hospital_episodes import check_goal_distance, draw_episode, hospital_layout
from .layouts import check_split, split_layout_seed, split_size
from .shaping import GeodesicPotential


class ShortRangeNavEnv(ShortRangeNavBase):
    """Drive a Pioneer 3-AT to a goal 1-10 m away in a hospital, avoiding walls, beds and people.

    ## Description

    The standard task of the short-range paper (section III.A) in a 2D pymunk world instead of
    Gazebo. Each episode picks a layout from a fixed pool of generated hospital plans (corridors,
    wards with beds and bedside tables, chairs, carts, standing people as circles), a
    collision-free start pose and a goal 1 to 10 m away (straight line) that the robot body can
    reach. The robot carries the paper's lidar: 180 degrees, 61 beams, 0.08 to 10 m, mounted
    0.16 m ahead of the centre.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``, normalised as SB3 expects; ``step`` de-normalises it (the
    paper's step method, item 1, and :func:`denormalise_action`):

    | index | meaning       | de-normalised                     |
    |-------|---------------|-----------------------------------|
    | 0     | linear speed  | ``v = (a0 + 1) / 2`` in [0, 1] m/s (no reversing) |
    | 1     | angular speed | ``w = a1`` in [-1, 1] rad/s         |

    Each command is held for ``dt = 0.1 s``: at most 0.1 m per step. Finite values outside
    ``[-1, 1]`` are clipped; an action that is not two finite numbers (NaN, inf, another shape, a
    string, ``None``) raises ``ValueError`` before the env changes.

    ## Observation Space

    ``Box(float32, (63,))``, normalised; the paper's quantities are recovered by the scales below.

    | index | quantity                                | raw units, bounds | observation, bounds  |
    |-------|-----------------------------------------|-------------------|----------------------|
    | 0     | goal distance r from the robot centre   | m, [0, 60]        | r / 10, [0, 6]       |
    | 1     | goal bearing theta, robot frame, CCW    | rad, [-pi, pi)    | theta / pi, [-1, 1]  |
    | 2..62 | lidar range k, beam at -90 + 3k degrees | m, [0.08, 10]     | range / 10, [0.008, 1] |

    With ``guide="map"`` (or ``"map_route"``) entries 0 and 1 are the distance and bearing of the
    guide's waypoint
    instead of the goal's (:class:`~cso_tutorial.navigation.guide.MapGuide`: a point 0.8 m down
    the path that Fast Marching plans on the cells the robot's own lidar has hit so far, unseen
    space counted free; the goal itself within 0.8 m). The space is the same.

    ## Rewards

    ``reward_mode="sparse"`` (default, the paper's equation 1): +1 when the goal is reached, -1 on
    a collision, 0 otherwise. ``reward_mode="shaped"`` adds progress toward the goal on every step:
    ``0.1 * (d_{t-1} - d_t)`` with d in metres (0.1 per metre gained, negative when moving away),
    plus the same terminal +1 / -1. The shaped return of an episode is therefore
    ``0.1 * (d_0 - d_T)`` plus the terminal term.

    Potential-based shaping (``shaping_weight = w > 0``, with ``reward_mode="sparse"``; Ng,
    Harada and Russell 1999): each step adds ``w_t * (gamma * Phi(s') - Phi(s))`` with
    ``Phi = -D``, ``D`` the geodesic distance (metres, around the obstacles, Fast Marching from
    the goal once per episode, :class:`~cso_tutorial.navigation.shaping.GeodesicPotential`), and
    ``Phi(s') = 0`` on the step that terminates the episode, so the optimal policies are the
    sparse task's. ``w_t`` is ``w``, or falls linearly to 0 over ``shaping_anneal_steps`` env
    steps. ``info`` then also holds ``potential`` (``Phi`` at the pose), ``shaping`` (the
    unweighted term) and ``shaping_weight`` (``w_t``).

    ## Starting State

    A layout drawn uniformly from the pool; the start is a cell centre with clearance >= 0.45 m
    (the robot can turn in place; every beam reads >= 0.30 m), heading uniform in [-pi, pi). The
    goal is a cell with clearance >= 0.40 m in the start's connected component of cells with
    clearance >= 0.35 m (the robot's half width plus 0.1 m), so the robot can reach it, at a
    straight-line distance d ~ U(1, 10) m in a uniform direction, and with a geodesic distance of
    at most ``max_detour * d`` (d itself when the straight segment keeps 0.35 m clearance, else
    Fast Marching on 0.2 m blocks, :func:`~cso_tutorial.navigation.hospital.geodesic_from`).
    That is the paper's short-range task, a local planner fed by a global one: goals behind a
    wall whose door is far away are excluded (they need a map, not a reactive policy). All draws
    come from ``self.np_random``.

    Layouts: the fixed pool (default: ``n_layouts`` layouts, hospital seeds ``layout_seed + k``,
    built once per process), or with ``layout_split`` the split's procedural layouts (hospital
    seeds of :data:`~cso_tutorial.navigation.layouts.LAYOUT_SPLITS`, disjoint between train,
    validation and test and from the fixed pools; generated on first use, the last
    ``LAYOUT_CACHE`` kept). A seeded reset always draws its layout; an unseeded one keeps the
    current layout for ``episodes_per_layout`` episodes in all (1: a new draw every episode).
    A split layout without a start/goal pair is skipped for another draw.
    ``reset(options={"layout": k})`` forces layout ``k`` (0-based in the pool or split; an
    integer: a float or a bool is refused before the reset changes anything).
    ``hospital_seed`` is the current layout's hospital seed.

    ## Episode End

    Terminated: the goal is reached (robot centre within 0.40 m, ``info["success"]``), or a
    collision (``info["collision"]``): any beam shorter than 0.25 m (``info["beam_collision"]``,
    the paper's rule) or physical contact of the footprint with an obstacle reported by the
    simulator (``info["contact"]``, e.g. the unseen rear corner while turning); a collision takes
    precedence over reaching the goal in the same step. Truncated: ``max_episode_steps``
    (default 300, the episode length the paper's A2C plateaus at, Fig. 9) steps without
    termination. ``info["outcome"]`` is the step's :class:`Outcome`; ``info`` also holds
    ``distance_to_goal``, ``start_distance``, ``path_length``, ``geodesic_distance`` (metres),
    ``min_range`` (shortest beam, metres) and ``layout`` (index in the pool or split), plus the
    shaping keys of Rewards when shaping is on.

    ## Arguments

    * ``render_mode``: ``None``, ``"rgb_array"`` (an ``(H, W, 3)`` uint8 frame) or ``"human"``
      (a matplotlib window, redrawn each step).
    * ``reward_mode``: ``"sparse"`` or ``"shaped"`` (see Rewards).
    * ``max_episode_steps``: step limit before truncation.
    * ``n_layouts``: size of the layout pool (default 16); layout k is
      ``generate_hospital(layout_seed + k)``. With ``layout_split``: the first ``n_layouts``
      layouts of the split (default: all of it, a million for ``"train"``).
    * ``layout_seed``: first hospital seed of the pool (use another one for held-out layouts);
      must stay 0 with ``layout_split``.
    * ``goal_distance``: ``(min, max)`` straight-line goal distance in metres, finite, with
      ``0 < min <= max <= MAX_GOAL_DISTANCE`` (:func:`check_goal_distance`).
    * ``max_detour``: largest geodesic over straight-line goal distance (>= 1).
    * ``layout_split``: None (the fixed pool) or ``"train"``, ``"validation"``, ``"test"``.
    * ``episodes_per_layout``: unseeded episodes per drawn layout (>= 1; above 1 amortises the
      20-30 ms a new split layout costs).
    * ``shaping_weight``, ``shaping_gamma``, ``shaping_anneal_steps``: potential-based shaping
      (see Rewards; weight 0, the default, is off).
    * ``guide``: ``"none"`` (the paper's observation), ``"map"`` or ``"map_route"`` (see
      Observation Space; :data:`~cso_tutorial.navigation.guide.GUIDE_SETTINGS`); ``self.guide``
      is the :class:`~cso_tutorial.navigation.guide.MapGuide` (None without).

    ## Version History

    * v0: initial version.

    Design note: the pool is fixed by ``layout_seed`` rather than drawn from ``np_random`` so that
    ``reset(seed=s)`` gives the same episode whatever came before (with a split too: the layout
    index is drawn from the seeded ``np_random``). ``reset`` with an explicit seed
    also rebuilds the pymunk space of the chosen layout, so no cached contact state of an earlier
    episode can change a single bit of a seeded episode.
    """

    #: Start poses tried per episode before giving up, and goals tried per start pose.
    START_TRIES, GOAL_TRIES = 200, 30
    #: Size of the fixed pool when ``n_layouts`` is not given.
    POOL_SIZE = 16
    #: Split layouts (plan, masks, world) an env keeps; the least recently used go first.
    LAYOUT_CACHE = 4
    #: Split layouts tried for one episode before giving up.
    LAYOUT_TRIES = 10

    def __init__(
        self,
        render_mode: str | None = None,
        reward_mode: str = "sparse",
        max_episode_steps: int = 300,
        n_layouts: int | None = None,
        layout_seed: int = 0,
        goal_distance: tuple[float, float] = (1.0, 10.0),
        max_detour: float = 1.5,
        *,
        layout_split: str | None = None,
        episodes_per_layout: int = 1,
        shaping_weight: float = 0.0,
        shaping_gamma: float = 0.99,
        shaping_anneal_steps: int | None = None,
        guide: str = "none",
    ) -> None:
        super().__init__(
            render_mode,
            reward_mode,
            max_episode_steps,
            shaping_weight=shaping_weight,
            shaping_gamma=shaping_gamma,
            shaping_anneal_steps=shaping_anneal_steps,
        )
        check_guide(guide)
        self.guide = None if guide == "none" else MapGuide(**GUIDE_SETTINGS[guide])
        self.waypoint: tuple[float, float] | None = None  # the guide's last waypoint
        self.layout_split = layout_split
        self.n_layouts = self._pool_size(n_layouts, layout_seed)
        if int(episodes_per_layout) < 1:
            raise ValueError(f"episodes_per_layout must be >= 1, got {episodes_per_layout}")
        self.episodes_per_layout = int(episodes_per_layout)
        self._layouts: OrderedDict[int, tuple[FloorPlan, NavMasks]] = OrderedDict()
        self._layout_uses = 0  # episodes begun in the current layout since it was drawn
        self.set_goal_distance(goal_distance)
        if not max_detour >= 1.0:
            raise ValueError(
                f"max_detour must be >= 1 (geodesic over straight distance), got {max_detour}"
            )
        self.layout_seed = int(layout_seed)
        self.max_detour = float(max_detour)
        n = PIONEER_LIDAR.n_beams
        low = np.concatenate([[0.0, -1.0], np.full(n, PIONEER_LIDAR.range_min / R_SCALE)])
        high = np.concatenate(
            [[R_MAX / R_SCALE, 1.0], np.full(n, PIONEER_LIDAR.range_max / R_SCALE)]
        )
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self._ranges = np.full(n, PIONEER_LIDAR.range_max)

    def _pool_size(self, n_layouts: int | None, layout_seed: int) -> int:
        """The number of layouts to draw from (``n_layouts`` resolved and checked)."""
        if self.layout_split is None:
            n = self.POOL_SIZE if n_layouts is None else int(n_layouts)
        else:
            size = split_size(check_split(self.layout_split))
            if int(layout_seed) != 0:
                raise ValueError(
                    f"layout_seed ({layout_seed}) picks the fixed pool's seeds; with "
                    f"layout_split={self.layout_split!r} the split's seeds are used: leave it 0"
                )
            n = size if n_layouts is None else int(n_layouts)
            if n > size:
                raise ValueError(f"n_layouts must be <= {size} for {self.layout_split!r}, got {n}")
        if n < 1:
            raise ValueError(f"n_layouts must be >= 1, got {n_layouts}")
        return n

    def set_goal_distance(self, goal_distance: tuple[float, float]) -> None:
        """Set the ``(min, max)`` straight-line goal distance of the next episodes, metres.

        A method rather than the attribute so that ``VecEnv.env_method`` reaches this env through
        its wrappers (``VecEnv.set_attr`` sets the outermost gymnasium wrapper's attribute only):
        the goal-distance curricula of the study call it.

        Raises:
            ValueError: Not two finite numbers ``0 < min <= max <= MAX_GOAL_DISTANCE``
                (:func:`check_goal_distance`).
        """
        self.goal_distance = check_goal_distance(goal_distance)

    # ----------------------------------------------------------------------------- layouts
    def hospital_seed_of(self, k: int) -> int:
        """The hospital seed of layout ``k`` (``layout_seed + k``, or the split's ``k``-th)."""
        if self.layout_split is None:
            return self.layout_seed + int(k)
        return split_layout_seed(self.layout_split, k)

    @property
    def hospital_seed(self) -> int:
        """The hospital seed of the current episode's layout (-1 before the first reset)."""
        return -1 if self.layout_index < 0 else self.hospital_seed_of(self.layout_index)

    def _layout(self, k: int) -> tuple[FloorPlan, NavMasks]:
        """Plan and masks of layout ``k``: from the process-wide cache for the fixed pool; for a
        split, generated on first use and kept among the last ``LAYOUT_CACHE`` (an evicted
        layout's world goes too)."""
        if self.layout_split is None:
            return hospital_layout(self.layout_seed + k)
        layout = self._layouts.get(k)
        if layout is not None:
            self._layouts.move_to_end(k)
            return layout
        plan = generate_hospital(self.hospital_seed_of(k))
        layout = self._layouts[k] = (plan, nav_masks(plan))
        while len(self._layouts) > self.LAYOUT_CACHE:
            old, _ = self._layouts.popitem(last=False)
            self._worlds.pop(old, None)
        return layout

    def _check_options(self, options: dict[str, Any]) -> None:
        """``options["layout"]``, when given and not None, must be an integer (not a bool, not a
        float, however integral) in ``[0, n_layouts)``; ValueError otherwise."""
        forced = options.get("layout")
        if forced is None:
            return
        if isinstance(forced, bool) or not isinstance(forced, int | np.integer):
            raise ValueError(
                f"options['layout'] must be an integer layout index in [0, {self.n_layouts}), "
                f"got {forced!r} ({type(forced).__name__})"
            )
        if not 0 <= forced < self.n_layouts:
            raise ValueError(f"options['layout'] must be in [0, {self.n_layouts}), got {forced!r}")

    def _choose_layout(self) -> int:
        """The layout of the next episode: ``options["layout"]`` when given (checked by
        :meth:`_check_options`); the current one while it has begun fewer than
        ``episodes_per_layout`` unseeded episodes; else a draw from ``self.np_random`` (always,
        in the default setting)."""
        forced = self._reset_options.get("layout")
        if forced is not None:
            k = int(forced)
            self._layout_uses = 0
        elif self._seeded or self.layout_index < 0 or self._layout_uses >= self.episodes_per_layout:
            k = int(self.np_random.integers(self.n_layouts))
            self._layout_uses = 0
        else:
            k = self.layout_index
        self._layout_uses += 1
        return k

    # ------------------------------------------------------------------------------- hooks
    def _make_world(self, k: int) -> World:
        plan, _ = self._layout(k)
        return World(plan, PIONEER_3AT, PIONEER_LIDAR, dt=DT)

    def _make_potential(self, goal: tuple[float, float]) -> GeodesicPotential:
        """Minus the geodesic distance to ``goal`` in the current layout (once per episode)."""
        plan, masks = self._layout(self.layout_index)
        return GeodesicPotential(plan, masks, goal)

    def geodesic_potential(self) -> GeodesicPotential:
        """The current episode's geodesic field to the goal (a fresh one per call, about a
        millisecond): what the shaping pays on, and what a privileged teacher plans with
        (:class:`~cso_tutorial.navigation.baseline.GeodesicExpert`); no policy observes it.

        Raises:
            RuntimeError: Before the first ``reset``.
        """
        if self.layout_index < 0:
            raise RuntimeError("call reset() before geodesic_potential()")
        return self._make_potential(self.goal)

    def _begin(self, episode: Episode) -> None:
        super()._begin(episode)
        if self.guide is not None:
            self.guide.reset(episode.pose, episode.goal)

    def _observe(self, pose: tuple[float, float, float]) -> np.ndarray:
        """Goal (or, with the guide, waypoint) polar coordinates and the lidar ranges
        (``self._ranges``) scaled by ``R_SCALE``."""
        if self.guide is not None:
            self.waypoint = self.guide.update(pose, self._ranges)
        obs = self._goal_observation(pose, 2 + len(self._ranges), self.waypoint)
        obs[2:] = self._ranges / R_SCALE
        return obs

    def _read_sensors(self) -> np.ndarray:
        return self.world.scan().ranges

    def _min_range(self) -> float:
        return float(self._ranges.min())

    def _draw_sensor(self, ax) -> None:
        from ..viz.plots import draw_scan

        draw_scan(ax, self.world.scan())

    def _draw_guide(self, ax) -> None:
        """The cells the guide has marked (orange) and its waypoint (a purple cross)."""
        guide = self.guide
        if guide is None or self.waypoint is None:
            return
        i, j = np.nonzero(guide.hits)
        if len(i):
            ax.scatter(*guide.centre(i, j), s=4, c="tab:orange", marker="s", zorder=3)
        ax.plot(*self.waypoint, marker="x", color="tab:purple", ms=9, mew=2, zorder=6)

    def _sample_episode(self) -> Episode:
        """Layout, start pose and goal (see Starting State), drawn from ``self.np_random``.

        1. Choose the layout (:meth:`_choose_layout`).
        2. Draw a start and a goal in it (:func:`~cso_tutorial.navigation.hospital_episodes.
           draw_episode`). In a split, a layout without a start/goal pair is replaced by a new
           draw, up to ``LAYOUT_TRIES`` layouts (unless ``options["layout"]`` forced it).

        Raises:
            RuntimeError: No start/goal pair after ``START_TRIES`` start poses (in every layout
                tried).
        """
        forced = self._reset_options.get("layout") is not None
        tries = 1 if self.layout_split is None or forced else self.LAYOUT_TRIES
        for _ in range(tries):
            k = self._choose_layout()
            plan, masks = self._layout(k)
            episode = draw_episode(
                self.np_random,
                plan,
                masks,
                self._world(k),
                k,
                goal_distance=self.goal_distance,
                max_detour=self.max_detour,
                start_tries=self.START_TRIES,
                goal_tries=self.GOAL_TRIES,
            )
            if episode is not None:
                return episode
            self._layout_uses = self.episodes_per_layout  # draw another layout next
        plan, _ = self._layout(k)
        raise RuntimeError(
            f"no start/goal pair found in {plan.name} after {self.START_TRIES} tries"
            + ("" if tries == 1 else f" (nor in {tries - 1} other layouts)")
        )


def reset_cost_ms(resets: int = 100, seed: int = 0, warmup: int = 64, **env_kwargs: Any) -> float:
    """Mean wall time of an unseeded ``reset`` of a :class:`ShortRangeNavEnv`, milliseconds.

    The env is made with ``env_kwargs`` (e.g. ``layout_split="train"``, or nothing for the fixed
    pool), reset once with ``seed`` and ``warmup`` more times (for the fixed pool: enough to build
    the world of every layout of the default pool, as training would), then timed over
    ``resets`` unseeded resets, as a training env resets.
    """
    env = ShortRangeNavEnv(**env_kwargs)
    env.reset(seed=seed)
    for _ in range(warmup):
        env.reset()
    t0 = time.perf_counter()
    for _ in range(resets):
        env.reset()
    return (time.perf_counter() - t0) * 1e3 / resets
