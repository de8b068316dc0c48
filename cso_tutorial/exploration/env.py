"""The exploration environment: a global policy picks frontier goals, the FMM local policy drives.

This closes the CSO paper's two-stage loop: every global step the env builds the state (occupancy
grid, frontier clusters, their frontier-based entropy and geodesic distance from the robot, the
valid-distance-range mask), a global policy picks a frontier, and the local policy
(:mod:`cso_tutorial.planning.local_policy`) drives there for up to ``K`` local steps of one
``(v, w)`` command, one range scan and one map update each.

This module is the gym shell, :class:`ExplorationEnv`: spaces, ``reset``, ``step``, the
observation and the info dict. What it runs lives next to it, one idea a module:

* :mod:`~cso_tutorial.exploration.config`: :class:`ExplorationConfig`, the two regimes
  (:data:`REGIMES`: ``"lidar"``, the CSO paper's real robot; ``"depth"``, its simulated
  experiments, the default) and the step budgets (:data:`STEP_BUDGETS`);
* :mod:`.starts`: start poses (:func:`start_pose`, a checked ``options["start"]``);
* :mod:`.state`: the episode's state (:class:`~.state.EpisodeState`: the map, the local
  policy, the counters and the paths);
* :mod:`.robot`: the robot in its pymunk world with the regime's sensor, and one local step
  (drive, scan, map);
* :mod:`.decision`: one global decision's state (:class:`Decision`: frontiers, distances,
  entropy, the valid-distance mask);
* :mod:`~cso_tutorial.exploration.drive`: the global step (:class:`~.drive.Explorer`: the
  goal, ``K`` local steps, the depth regime's look-around, the blacklist, the reward, the
  episode end; :class:`GoalStatus`);
* :mod:`.outputs`: the observation, the info dict and the snapshot.

The decision-level model (:mod:`.decision_model`) runs the same global step on a copy of the
env's state, in a world without physics.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..mapping.occupancy import OccupancyGrid
from ..planning.local_policy import LocalPolicy
from ..world.floorplan import FloorPlan
from ..world.generate import CATEGORIES, generate_floorplan
from ..world.sim import World
from . import outputs
from .config import (
    REGIMES,
    REWARDS,
    STEP_BUDGET,
    STEP_BUDGETS,
    ExplorationConfig,
    make_config,
    step_budget,
)
from .decision import Decision
from .drive import CURVE_KEYS, NO_PROGRESS_M, NO_PROGRESS_M2, Explorer, GoalStatus
from .observation import F_MAX, N_MAX, P_MAX, XY_SCALE_M, observation_space
from .robot import make_world, map_scan
from .starts import START_SEED, check_start, random_start, start_pose
from .state import EpisodeState, StateViews


class ExplorationEnv(StateViews, gym.Env):
    """Active scene mapping with a LIMO and a 360-degree lidar or a depth camera (the regime,
    ``config.sensor``), one global step per decision.

    ## Description

    The robot starts in an unknown floor plan with an empty log-odds occupancy grid. Every global
    step the agent picks one frontier node as the long-term goal; the FMM local policy drives
    towards it for at most ``K = local_steps`` local steps (ending the global step early when
    the goal is reached, its frontier has been explored, or the robot is stuck). Each local step
    holds one ``(v, w)`` command for ``dt`` seconds in the pymunk world, then takes one scan of
    the regime's range sensor and integrates it.

    ## Action Space

    ``Discrete(F_MAX)``: the row of a frontier node. The valid-distance-range mask
    (:meth:`action_masks`, ``info["action_mask"]``) is what Greedy-Dist, Greedy-Info and CSO
    choose from; any reachable row is accepted, inside the mask or not (the explore_lite
    baseline ignores the mask). A padded or unreachable row of the space falls back to row 0,
    the nearest reachable frontier, and sets ``info["invalid_action"]`` (so that ``check_env``'s
    and any random agent's actions run).

    The action must be an integer in ``0 .. F_MAX - 1``: a Python ``int``, a numpy integer
    scalar or a 0-d integer array (anything Python's index protocol reads as an integer).
    ``step`` raises, before anything changes, ``TypeError`` for a ``bool``, a ``str``, any float
    (``2.0`` included: a float row is a bug upstream, never rounded), ``nan``/``inf`` or an array
    with elements, and ``ValueError`` for an integer outside ``0 .. F_MAX - 1``.

    ## Observation Space

    A ``Dict`` (the CSO policy's input; sizes and scale in :mod:`.observation`):

    * ``"map"``: ``(6, 120, 120)`` float32 in [0, 1], the critic channels (obstacle, frontiers,
      robot position, trajectory, explored, explorable) on a 480 x 480 canvas max-pooled by 4;
    * ``"nodes"``: ``(N_MAX, 5)`` float32: ``F_MAX`` frontier rows (sorted by distance), then
      ``P_MAX`` explored-path rows (the robot's global-step positions, most recent last, the
      last being the current robot node). Features ``(x, y)`` relative to the robot / 10 m,
      semantic label (1 frontier, 0 path), history label (1 current robot node), entropy
      ``I / (pi r_info^2)`` (frontiers only; about 1 for an all-unknown disc);
    * ``"node_mask"``: ``(N_MAX,)`` int8, 1 for real nodes;
    * ``"edges"``: ``(N_MAX, N_MAX)`` float32 distances ``l_ij`` in metres: geodesic (FMM from
      the robot) between the current robot node and each frontier, Euclidean between the other
      pairs; padded or unreachable 1000 (one FMM per decision keeps the planning time within
      the CSO paper's budget: a documented deviation from all-pairs geodesics);
    * ``"action_mask"``: ``(F_MAX,)`` int8, the valid-distance-range mask (frontier reachable and
      ``D_f <= D_min + delta_m``); never all zero while a frontier is reachable.

    ## Rewards

    ``config.reward`` picks one of :data:`REWARDS`:

    * ``"area"`` (default): per global step ``area_reward_per_m2 * (new explored m^2) -
      path_cost_per_m * (metres driven)``; defaults 0.02 per m^2 (Active Neural SLAM) and
      0.01 per m. It keeps paying after the coverage that the benchmark measures is reached;
    * ``"time"``: ``-(local steps of the global step) / K``, -1 per ``K`` local steps until the
      episode ends: its return is minus the time to the coverage goal in global steps (or to the
      budget), which is what the evaluation measures (steps to a coverage level).

    ## Starting State

    The plan's start pose, ``options["start"]`` (a pose ``(x, y, theta)``, e.g. from
    :func:`start_pose`), or a random traversable pose with ``random_start``; one scan integrated.
    ``reset`` refuses (ValueError, before the episode starts) an ``options["start"]`` off the
    plan's explorable free space: outside the map, on an occupied or unknown cell (inside a
    thick wall too), in a circle, in a free pocket cut off from the plan's start, or where the
    footprint overlaps a wall. In the depth regime, when that scan shows no valid frontier, the
    robot turns in place (at most a full turn) until one shows; ``reset``'s info then holds that
    ``local_curve`` (row 0: the first scan).

    ## Episode End

    Terminated when the coverage reaches ``coverage_goal`` or no reachable frontier is left;
    truncated when the local-step budget ``max_steps`` is used up.

    ## Arguments

    ``plan`` (a :class:`FloorPlan`) or ``category`` (+ ``map_seed``; without one every reset
    draws a new plan from the env's generator), ``config`` (:class:`ExplorationConfig`),
    ``render_mode`` (``"rgb_array"`` or None). ``reset(options={"plan": plan})`` switches plans,
    ``reset(options={"start": (x, y, theta)})`` sets the start pose.

    ## Info

    ``action_mask``, ``frontier_distance_m`` / ``frontier_info`` / ``frontier_size_m``
    ``(F_MAX,)`` (``inf`` / 0 / 0 padded; metres, bit m^2, metres), ``frontier_xy``
    ``(F_MAX, 2)`` (0 padded), ``n_frontiers``, ``coverage``, ``explored_m2``, ``path_m``,
    ``steps`` (local steps so far), ``global_steps``, ``planning_ms`` (the state part of the
    decision: frontiers, entropy, FMM, mask) and ``map_ms`` (observation building, including
    the critic channels); after a step also ``goal_xy``, ``goal_status`` (a
    :class:`GoalStatus`: ``reached``, ``explored``, ``budget``, ``stuck``, ``unreachable``,
    ``out of steps``, ``no frontier``), ``invalid_action`` and ``local_curve`` (per local step
    of the global step: ``step``, ``explored_m2``, ``coverage``, ``path_m``, ``x``, ``y``). The
    two ``*_ms`` keys are wall times, the only part of an episode that is not bit-for-bit
    reproducible. ``known_map``, for policies that plan in the map (the RRT of
    :mod:`.rrt`), is a dict of the decision's known map: ``pose`` (the robot's ``(x, y,
    theta)``), ``traversable`` (the decision's ``(H, W)`` bool traversable map: known free,
    obstacles inflated by the local policy's ``inflation_m``; the decision's own array, not a
    copy: read it, never write it), ``unknown`` (``(H, W)`` bool, neither known free nor known
    occupied), ``origin`` (the world ``(x, y)`` of cell ``(0, 0)``'s corner), ``resolution``
    (metres per cell) and ``r_info_m`` (the frontier-entropy radius).

    ## Version History

    * v0: first version; later the depth regime (``sensor="depth"``) and
      ``options["start"]``, the lidar regime unchanged.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    #: The global step's engine, one per episode (a subclass may time or trace it).
    explorer_type: type[Explorer] = Explorer

    def __init__(
        self,
        plan: FloorPlan | None = None,
        category: str | None = None,
        map_seed: int | None = None,
        config: ExplorationConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        if plan is None and category is None:
            category = "small"
        if plan is not None and category is not None:
            raise ValueError("ExplorationEnv: pass either plan or category, not both")
        if category is not None and category not in CATEGORIES:
            raise ValueError(
                f"ExplorationEnv: unknown category {category!r}; allowed: {', '.join(CATEGORIES)}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.config = config or ExplorationConfig()
        self.fixed_plan, self.category, self.map_seed = plan, category, map_seed
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(F_MAX)
        self.observation_space = observation_space()
        self.explorer: Explorer | None = None
        self._plan: FloorPlan | None = None
        self._world: World | None = None
        self._map_ms = 0.0

    # ------------------------------------------------------------------ what it holds
    @property
    def plan(self) -> FloorPlan | None:
        """The episode's floor plan, the ground truth (None before the first reset)."""
        return self._plan

    @plan.setter
    def plan(self, plan: FloorPlan) -> None:
        self._plan = plan
        if self.explorer is not None:
            self.explorer.plan = plan

    @property
    def world(self) -> World | None:
        """The pymunk world the robot drives in (None before the first reset)."""
        return self._world

    @world.setter
    def world(self, world: World) -> None:
        self._world = world
        if self.explorer is not None:
            self.explorer.world = world

    @property
    def state(self) -> EpisodeState | None:
        """The episode's state (None before the first reset)."""
        return None if self.explorer is None else self.explorer.state

    @property
    def decision(self) -> Decision | None:
        """The current global decision (None before the first reset)."""
        return None if self.explorer is None else self.explorer.state.decision

    # --------------------------------------------------------------------------- episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        cfg = self.config
        plan = options.get("plan", self.fixed_plan)
        if plan is None:
            ms = (
                self.map_seed
                if self.map_seed is not None
                else int(self.np_random.integers(2**31 - 1))
            )
            plan = generate_floorplan(self.category, ms)
        if not isinstance(plan, FloorPlan):
            raise ValueError(f"options['plan'] must be a FloorPlan, got {type(plan).__name__}")
        start = check_start(options["start"], plan) if "start" in options else None
        if plan is not self.plan or self.world is None:
            self.world = make_world(cfg, plan)
            self.plan = plan
        grid = OccupancyGrid.for_plan(plan)
        local = LocalPolicy(cfg.robot, cfg.dt, plan.resolution, plan.origin, cfg.local)
        if start is None:
            start = (
                random_start(plan, local.inflation_m, self.np_random)
                if cfg.random_start
                else plan.start
            )
        pose = self.world.reset(start)
        scan_rng = self.np_random if cfg.lidar_noise else None
        map_scan(self.world, grid, pose, scan_rng)
        state = EpisodeState.begin(grid, local, step_budget(cfg, plan), pose)
        self.explorer = self.explorer_type(cfg, plan, self.world, state, scan_rng)
        state.decision = self.explorer.decide()
        curve = self.explorer.start_spin()
        obs, info = self._observation(), self._info()
        if curve is not None:
            info["local_curve"] = curve
        return obs, info

    def action_masks(self) -> np.ndarray:
        """``(F_MAX,)`` bool, the valid frontier rows (sb3-contrib's MaskablePPO convention)."""
        return outputs.action_mask(self.decision)

    def step(self, action):
        """One global step: drive to frontier row ``action`` for up to ``K`` local steps
        (:meth:`Explorer.step <.drive.Explorer.step>`).

        Raises:
            ValueError: called before :meth:`reset`, or ``action`` outside ``0 .. F_MAX - 1``.
            TypeError: ``action`` is not an integer (see the class docstring's Action Space).
        """
        if self.decision is None:
            raise ValueError("ExplorationEnv.step called before reset")
        return self.explorer.step(action, self._observation, self._info)

    def coverage(self) -> float:
        """Explored and explorable over explorable, in [0, 1]."""
        return self.explorer.coverage()

    # ------------------------------------------------------------------------ observation
    def _observation(self) -> dict[str, np.ndarray]:
        obs, self._map_ms = outputs.observation(self.explorer)
        return obs

    def _info(self) -> dict:
        return outputs.info(self.explorer, self._map_ms)

    # ---------------------------------------------------------------------------- render
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .render import render_frame

        return render_frame(self.snapshot())

    def snapshot(self) -> dict:
        """What a picture of the current state needs (small: int8 map states and points)."""
        return outputs.snapshot(self.explorer)


__all__ = [
    "CURVE_KEYS",
    "F_MAX",
    "N_MAX",
    "NO_PROGRESS_M",
    "NO_PROGRESS_M2",
    "P_MAX",
    "REGIMES",
    "REWARDS",
    "START_SEED",
    "STEP_BUDGET",
    "STEP_BUDGETS",
    "XY_SCALE_M",
    "Decision",
    "ExplorationConfig",
    "ExplorationEnv",
    "GoalStatus",
    "make_config",
    "start_pose",
    "step_budget",
]
