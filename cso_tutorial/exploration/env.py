"""The exploration environment: a global policy picks frontier goals, the FMM local policy drives.

This closes the CSO paper's two-stage loop: every global step the env builds the state (occupancy
grid, frontier clusters, their frontier-based entropy and geodesic distance from the robot, the
valid-distance-range mask), a global policy picks a frontier, and the local policy
(:mod:`cso_tutorial.planning.local_policy`) drives there for up to ``K`` local steps of one
``(v, w)`` command, one range scan and one map update each.

Two regimes (``ExplorationConfig.sensor``, :data:`REGIMES`): ``"lidar"``, the CSO paper's real
robot (a 360-degree YDLIDAR X2L, 8 m; the default, and exactly the behaviour before the depth
regime existed), and ``"depth"``, our stand-in for the paper's simulated experiments and the
comparison regime. The paper's supplement does not name the sensor of its simulated runs; the
methods it compares with (Active Neural SLAM, NeuralCoMapping) map from an egocentric depth
camera, and the LIMO carries one: here its ORBBEC Dabai as a 67.9-degree, 0.3 to 3.0 m fan
0.1 m ahead of the centre. With the narrow view the goal
choice matters, and two behaviours are on in the depth regime only (each can be set by hand):
a look-around at a reached goal whose frontier is still unknown
(:meth:`~ExplorationEnv._look_around`), and a spin in place when no frontier is valid
(:meth:`~ExplorationEnv._spin_for_frontiers`, e.g. a start facing a wall closer than 0.3 m).
In both regimes the local policy's ``robust_turns`` are on (a robot wedged at a wall end turns
the long way round, or one way until it can drive clear, instead of swinging back and forth on
the spot). Budgets: :data:`STEP_BUDGETS`.

One global step (:meth:`ExplorationEnv.step`) runs these named steps, in order:

1. :meth:`~ExplorationEnv._check_action`: the action must be an integer row of
   ``Discrete(F_MAX)`` (raises before anything changes);
2. :meth:`~ExplorationEnv._goal_row`: a padded or unreachable row falls back to row 0;
3. :meth:`~ExplorationEnv._drive_to_goal`: up to ``K`` local steps, ending with a
   :class:`GoalStatus`; in each, :meth:`~ExplorationEnv._local_command` picks the command and
   :meth:`~ExplorationEnv._local_step` drives and maps;
4. :meth:`~ExplorationEnv._give_up_if_hopeless`: blacklist a goal the robot cannot get to;
5. the reward, the next decision (:meth:`~ExplorationEnv._decide`) and the episode end.
"""

from __future__ import annotations

import math
import operator
import time
import zlib
from dataclasses import dataclass, field, replace
from enum import StrEnum

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from scipy import ndimage

from ..mapping.channels import critic_channels
from ..mapping.entropy import R_INFO_M, frontier_entropy
from ..mapping.frontiers import (
    MIN_CLUSTER_CELLS,
    OBSTACLE_DILATION_M,
    frontier_clusters,
    frontier_mask,
)
from ..mapping.occupancy import KNOWN_THRESHOLD, OccupancyGrid
from ..planning.fmm import DistanceField, geodesic_field, traversable_map, world_to_fractional_ij
from ..planning.local_policy import LocalCommand, LocalPolicy, LocalPolicyConfig, Status
from ..world.floorplan import FloorPlan
from ..world.generate import CATEGORIES, generate_floorplan
from ..world.lidar import Lidar
from ..world.robots import LIMO, ORBBEC_DABAI, YDLIDAR_X2L, LidarSpec, RobotSpec, with_noise
from ..world.sim import World, wrap_angle
from .observation import (
    F_MAX,
    MAP_POOL,
    N_MAX,
    NODE_FEATURES,
    P_MAX,
    UNREACHABLE_M,
    XY_SCALE_M,
    empty_map,
    observation_space,
    valid_distance_mask,
)

#: A global step that drives less than this (m) and maps less than NO_PROGRESS_M2 (m^2) made no
#: progress: its goal is blacklisted.
NO_PROGRESS_M = 0.1
NO_PROGRESS_M2 = 0.1
#: Keys of ``info["local_curve"]``: one value per local step of the global step.
CURVE_KEYS = ("step", "explored_m2", "coverage", "path_m", "x", "y")
#: The rewards ``ExplorationConfig.reward`` may name (see the env's Rewards section).
REWARDS = ("area", "time")
#: The exploration regimes, the values of ``ExplorationConfig.sensor``: which range sensor maps.
REGIMES = {
    "lidar": "the CSO paper's real robot: a 360-degree YDLIDAR X2L, 0.12 to 8 m",
    "depth": "a stand-in for the CSO paper's simulated experiments (whose sensor it does not "
    "name): egocentric depth, as Active Neural SLAM and NeuralCoMapping map, from the LIMO's "
    "ORBBEC Dabai as a 67.9-degree fan, 0.3 to 3.0 m",
}
#: Local-step budget per episode when none is given, by regime and size category. The depth
#: budgets leave Greedy-Info at least 1.5 times the local steps it needed to reach 95 % on the
#: validation split from 3 start poses per scene (at most 151, 501, 1238 and 2606 steps on
#: small, middle, large and super-large scenes; every episode got there).
STEP_BUDGETS = {
    "lidar": {"small": 500, "middle": 1000, "large": 2000, "super-large": 3000},
    "depth": {"small": 500, "middle": 1000, "large": 2000, "super-large": 4000},
}
#: The lidar regime's budgets (the default regime).
STEP_BUDGET = STEP_BUDGETS["lidar"]


class GoalStatus(StrEnum):
    """How a global step's drive ended (``info["goal_status"]``; a ``str`` Enum, so
    ``GoalStatus.REACHED == "reached"``).

    Attributes:
        REACHED: The local policy reached the goal cell.
        EXPLORED: The goal's frontier got explored on the way (no unknown cell within 2 cells).
        BUDGET: The ``K`` local steps of the global step were used up.
        STUCK: The local policy was stuck twice in a row (once more after a fresh replan).
        UNREACHABLE: The goal field is ``inf`` around the robot, even after a replan.
        OUT_OF_STEPS: The episode's local-step budget ``max_steps`` is used up.
        NO_FRONTIER: ``step`` was called with no reachable frontier left (the episode is over).
    """

    REACHED = "reached"
    EXPLORED = "explored"
    BUDGET = "budget"
    STUCK = "stuck"
    UNREACHABLE = "unreachable"
    OUT_OF_STEPS = "out of steps"
    NO_FRONTIER = "no frontier"


#: Local-policy statuses that end a drive when a replan does not help.
_GIVE_UP = (Status.STUCK, Status.UNREACHABLE)


@dataclass(frozen=True)
class ExplorationConfig:
    """Settings of :class:`ExplorationEnv`; every length in metres, time in seconds.

    Attributes:
        robot: Footprint and speed limits (the AgileX LIMO).
        sensor: The regime, one of :data:`REGIMES`: ``"lidar"`` maps with ``lidar`` at the
            robot's ``lidar_offset`` (the CSO paper's real robot; the default), ``"depth"`` with
            ``depth`` at its ``camera_offset``, looking forward (the paper's simulated
            experiments, the comparison regime).
        lidar: The scanner of the lidar regime (YDLIDAR X2L: 360 degrees, 500 beams, 0.12 to 8 m).
        depth: The depth camera of the depth regime, a 2D fan (ORBBEC Dabai: 67.9 degrees, 120
            beams, 0.3 to 3.0 m, too-close returns invalid).
        lidar_noise: Add the X2L datasheet noise (drawn from the env's generator) to the range
            sensor of the regime.
        local_steps: ``K``, local steps per global step (the CSO paper: 25 in simulation).
        dt: Seconds each local command is held; ``v_max * dt`` = 0.25 m for the LIMO.
        max_steps: Local-step budget of an episode (truncation); None picks
            :data:`STEP_BUDGET` by the map's size category.
        coverage_goal: The episode terminates at this coverage ratio.
        delta_m: Width of the valid distance range above the nearest reachable frontier.
        r_info_m: Radius of the frontier-based entropy disc.
        frontier_dilation_m: No frontier cell within this distance of an obstacle.
        min_frontier_cells: Smaller frontier clusters are dropped.
        area_reward_per_m2: Reward per m^2 of newly explored area (Active Neural SLAM: 0.02).
        path_cost_per_m: Reward subtracted per metre driven (0.01: one metre is worth the same
            as half a square metre of new map, so detours cost but never dominate).
        reward: ``"area"`` (the two terms above) or ``"time"`` (-1 per ``K`` local steps), one
            of :data:`REWARDS` (see the env's Rewards section).
        replan_every: The local policy recomputes its distance-to-goal field on the newest
            map every this many local steps (and whenever it reports being stuck).
        blacklist_radius_m: Frontier cells this close to a goal the robot gave up on (stuck,
            or reached but still a frontier) are no longer candidates (ROS explore_lite).
        max_cells: FMM coarsening threshold (:func:`~cso_tutorial.planning.fmm.geodesic_distance`).
        map_channels: Build the critic's ``"map"`` observation (about 15 ms per global step);
            False leaves it zero, for policies that do not read it.
        random_start: Draw the start pose from the env's generator (a traversable cell with a
            random heading) instead of the plan's start.
        look_around: At a reached goal whose frontier is still unknown, turn in place towards
            the unknown cells next to it before giving the goal up (a forward camera arrives
            looking along its path, often past the unknown; a 360-degree lidar has seen all
            there is to see). None: on in the depth regime, off in the lidar regime.
        local: Local-policy tunables.
    """

    robot: RobotSpec = LIMO
    sensor: str = "lidar"
    lidar: LidarSpec = YDLIDAR_X2L
    depth: LidarSpec = ORBBEC_DABAI
    lidar_noise: bool = False
    local_steps: int = 25
    dt: float = 0.25
    max_steps: int | None = None
    coverage_goal: float = 0.98
    delta_m: float = 4.0
    r_info_m: float = R_INFO_M
    frontier_dilation_m: float = OBSTACLE_DILATION_M
    min_frontier_cells: int = MIN_CLUSTER_CELLS
    area_reward_per_m2: float = 0.02
    path_cost_per_m: float = 0.01
    replan_every: int = 5
    blacklist_radius_m: float = 0.5
    max_cells: int | None = 40_000
    map_channels: bool = True
    random_start: bool = False
    look_around: bool | None = None
    local: LocalPolicyConfig = field(default_factory=LocalPolicyConfig)
    reward: str = "area"

    def __post_init__(self) -> None:
        if self.reward not in REWARDS:
            raise ValueError(
                f"ExplorationConfig.reward must be one of {', '.join(REWARDS)}, got {self.reward!r}"
            )
        if self.sensor not in REGIMES:
            raise ValueError(
                f"ExplorationConfig.sensor must be one of {', '.join(REGIMES)}, got {self.sensor!r}"
            )
        positive = ("local_steps", "dt", "r_info_m", "replan_every", "min_frontier_cells")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"ExplorationConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(
                f"ExplorationConfig.max_steps must be >= 1 or None, got {self.max_steps}"
            )
        if not 0.0 < self.coverage_goal <= 1.0:
            raise ValueError(
                f"ExplorationConfig.coverage_goal must be in (0, 1], got {self.coverage_goal}"
            )
        for name in (
            "delta_m",
            "frontier_dilation_m",
            "area_reward_per_m2",
            "path_cost_per_m",
            "blacklist_radius_m",
        ):
            if not getattr(self, name) >= 0:
                raise ValueError(
                    f"ExplorationConfig.{name} must be >= 0, got {getattr(self, name)}"
                )
        if self.robot.v_max * self.dt > 0.25 + 1e-9:
            raise ValueError(
                f"ExplorationConfig.dt = {self.dt} s lets the robot move "
                f"{self.robot.v_max * self.dt:.3f} m per local step; the limit is 0.25 m"
            )

    @property
    def looks_around(self) -> bool:
        """``look_around``, None replaced by the regime's choice (on with the depth camera)."""
        return self.sensor == "depth" if self.look_around is None else bool(self.look_around)

    @property
    def range_sensor(self) -> LidarSpec:
        """The range sensor of the regime: ``lidar`` or ``depth``."""
        return self.depth if self.sensor == "depth" else self.lidar

    @property
    def sensor_offset_m(self) -> float:
        """The range sensor's mount ahead of the robot's centre, metres (``lidar_offset`` or
        ``camera_offset`` of ``robot``)."""
        return self.robot.camera_offset if self.sensor == "depth" else self.robot.lidar_offset


@dataclass
class Decision:
    """The state of one global decision (frontier rows in observation order).

    Attributes:
        distance_m: ``(F,)`` geodesic distance robot -> frontier goal cell, ``inf`` unreachable.
        info_bits_m2: ``(F,)`` frontier-based entropy at the goal cell, bit m^2.
        size_m: ``(F,)`` cluster length, metres (cells x resolution).
        goal_ij: ``(F, 2)`` goal cells: each cluster's reachable cell nearest the robot.
        goal_xy: ``(F, 2)`` the goal cells' centres, metres.
        valid: ``(F,)`` bool valid-distance-range mask.
        frontier: ``(H, W)`` frontier mask.
        traversable: ``(H, W)`` traversable map.
        distance_field: Geodesic distance from the robot (``.full()`` for the ``(H, W)``
            array in metres).
        n_clusters: Frontier clusters found before truncation to ``F_MAX``.
        state_ms: Wall time to build this state (frontiers, entropy, FMM, mask), ms.
        timings_ms: ``state_ms`` by stage: traversable, frontiers, fmm, distances, entropy,
            mask (stages that did not run are absent).
    """

    distance_m: np.ndarray
    info_bits_m2: np.ndarray
    size_m: np.ndarray
    goal_ij: np.ndarray
    goal_xy: np.ndarray
    valid: np.ndarray
    frontier: np.ndarray
    traversable: np.ndarray
    distance_field: DistanceField
    n_clusters: int
    state_ms: float
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.distance_m)


class _Stopwatch:
    """Lap times in ms since the previous lap (``laps``) and in total (``total_ms``)."""

    def __init__(self) -> None:
        self.t0 = self.t = time.perf_counter()
        self.laps: dict[str, float] = {}

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = (now - self.t) * 1e3
        self.t = now

    @property
    def total_ms(self) -> float:
        return (self.t - self.t0) * 1e3


class ExplorationEnv(gym.Env):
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
        self.plan: FloorPlan | None = None
        self.world: World | None = None
        self.decision: Decision | None = None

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
        start = _check_start(options["start"], plan) if "start" in options else None
        if plan is not self.plan or self.world is None:
            self.world = self._make_world(plan)
            self.plan = plan
        self.max_steps = step_budget(cfg, plan)
        self.grid = OccupancyGrid.for_plan(plan)
        self.local = LocalPolicy(cfg.robot, cfg.dt, plan.resolution, plan.origin, cfg.local)
        self.inflation_m = self.local.inflation_m
        if start is None:
            start = self._random_start() if cfg.random_start else plan.start
        pose = self.world.reset(start)
        self.start = pose
        self._scan_rng = self.np_random if cfg.lidar_noise else None
        self.grid.integrate(self.world.scan(self._scan_rng), pose)
        self.steps, self.path_m, self.global_steps = 0, 0.0, 0
        self.trajectory: list[tuple[float, float]] = [(pose[0], pose[1])]
        self.path_nodes: list[tuple[float, float]] = [(pose[0], pose[1])]
        self.blacklist: list[tuple[float, float]] = []
        self.last_goal_xy: tuple[float, float] | None = None
        self.decision = self._decide()
        if not (cfg.looks_around and not self.decision.valid.any()):
            return self._observation(), self._info()
        curve = {
            "step": [0],
            "explored_m2": [self.grid.explored_area_m2()],
            "coverage": [self.coverage()],
            "path_m": [0.0],
            "x": [pose[0]],
            "y": [pose[1]],
        }
        self._spin_for_frontiers(curve)
        obs, info = self._observation(), self._info()
        info["local_curve"] = {k: np.asarray(v) for k, v in curve.items()}
        return obs, info

    def _spin_for_frontiers(self, curve: dict[str, list]) -> None:
        """With no valid frontier, turn in place for at most one full turn, deciding again
        after every local step, until a valid frontier appears (the look-around; a forward
        camera that starts facing a wall closer than its minimum range sees nothing at all).
        The local steps go to ``curve``; the episode's step budget is respected."""
        cfg = self.config
        turn = cfg.robot.w_max * cfg.dt
        for _ in range(math.ceil(2 * math.pi / turn)):
            if self.decision.valid.any() or self.steps >= self.max_steps:
                return
            x, y, th = self.world.pose
            left = (x + math.cos(th + 0.5 * math.pi), y + math.sin(th + 0.5 * math.pi))
            cmd = self.local.look_command(self.world.pose, left, self.grid.occupied)
            if cmd.status != Status.MOVING:
                return
            self._local_step(cmd, curve)
            self.decision = self._decide()

    def _make_world(self, plan: FloorPlan) -> World:
        """The pymunk world of ``plan`` with the regime's range sensor at its mount."""
        cfg = self.config
        spec = with_noise(cfg.range_sensor) if cfg.lidar_noise else cfg.range_sensor
        if cfg.sensor == "lidar":
            return World(plan, cfg.robot, spec, cfg.dt)
        world = World(plan, cfg.robot, None, cfg.dt)
        world.lidar = Lidar(spec, cfg.sensor_offset_m)
        return world

    def _random_start(self) -> tuple[float, float, float]:
        plan = self.plan
        trav = traversable_map(plan.free, plan.solid, self.inflation_m, plan.resolution)
        trav &= plan.reachable
        ii, jj = np.nonzero(trav)
        if ii.size == 0:
            raise ValueError(f"plan {plan.name!r} has no cell where the robot fits")
        k = int(self.np_random.integers(ii.size))
        x, y = plan.cell_to_world(ii[k], jj[k])
        return float(x), float(y), float(self.np_random.uniform(-np.pi, np.pi))

    def action_masks(self) -> np.ndarray:
        """``(F_MAX,)`` bool, the valid frontier rows (sb3-contrib's MaskablePPO convention)."""
        mask = np.zeros(F_MAX, dtype=bool)
        if self.decision is not None:
            mask[: self.decision.n] = self.decision.valid
        return mask

    def step(self, action):
        """One global step: drive to frontier row ``action`` for up to ``K`` local steps.

        Raises:
            ValueError: called before :meth:`reset`, or ``action`` outside ``0 .. F_MAX - 1``.
            TypeError: ``action`` is not an integer (see the class docstring's Action Space).
        """
        if self.decision is None:
            raise ValueError("ExplorationEnv.step called before reset")
        row = self._check_action(action)
        if not np.isfinite(self.decision.distance_m).any():
            return self._step_after_end()
        row, invalid = self._goal_row(row)
        dec = self.decision
        goal_xy = (float(dec.goal_xy[row, 0]), float(dec.goal_xy[row, 1]))
        goal_ij = (int(dec.goal_ij[row, 0]), int(dec.goal_ij[row, 1]))
        self.last_goal_xy = goal_xy
        explored0, path0, steps0 = self.grid.explored_area_m2(), self.path_m, self.steps
        self.local.set_goal(goal_xy, dec.traversable)
        status, curve = self._drive_to_goal(goal_ij)
        new_m2 = self.grid.explored_area_m2() - explored0
        driven = self.path_m - path0
        self._give_up_if_hopeless(goal_xy, goal_ij, status, driven, new_m2)
        self.global_steps += 1
        pose = self.world.pose
        self.path_nodes.append((pose[0], pose[1]))
        cfg = self.config
        self.decision = self._decide()
        if cfg.looks_around and not self.decision.valid.any():
            self._spin_for_frontiers(curve)
        reward = self._reward(explored0, path0, steps0)
        coverage = self.coverage()
        terminated = bool(coverage >= cfg.coverage_goal or not self.decision.valid.any())
        truncated = bool(not terminated and self.steps >= self.max_steps)
        info = self._info()
        info.update(
            goal_xy=goal_xy,
            goal_status=status,
            invalid_action=invalid,
            local_curve={k: np.asarray(v) for k, v in curve.items()},
        )
        return self._observation(), float(reward), terminated, truncated, info

    def _reward(self, explored0: float, path0: float, steps0: int) -> float:
        """The global step's reward (``config.reward``), from the explored area (m^2), path (m)
        and local steps at its start."""
        cfg = self.config
        if cfg.reward == "time":
            return -(self.steps - steps0) / cfg.local_steps
        new_m2 = self.grid.explored_area_m2() - explored0
        return cfg.area_reward_per_m2 * new_m2 - cfg.path_cost_per_m * (self.path_m - path0)

    @staticmethod
    def _check_action(action) -> int:
        """The frontier row ``action`` names, as an int, or a clear error (no state changes).

        Raises:
            TypeError: ``action`` is a bool, a str, a float, an array with elements, or anything
                else that is not an integer.
            ValueError: the integer is outside ``0 .. F_MAX - 1``.
        """
        allowed = (
            f"an integer frontier row 0 .. {F_MAX - 1} of Discrete({F_MAX}): a Python int, a "
            "numpy integer or a 0-d integer array"
        )
        if isinstance(action, np.ndarray):
            what = f"an array of shape {action.shape} and dtype {action.dtype}"
        else:
            what = f"{action!r:.60} of type {type(action).__name__}"
        if isinstance(action, bool | np.bool_):
            raise TypeError(f"ExplorationEnv.step: action must be {allowed}, got {what}")
        try:
            row = operator.index(action)
        except TypeError:
            raise TypeError(f"ExplorationEnv.step: action must be {allowed}, got {what}") from None
        if not 0 <= row < F_MAX:
            raise ValueError(
                f"ExplorationEnv.step: action {row} is out of range; allowed: {allowed}"
            )
        return row

    def _step_after_end(self):
        """The step of an episode with no reachable frontier left: nothing moves, reward 0,
        terminated, ``goal_status`` :attr:`GoalStatus.NO_FRONTIER`."""
        info = self._info()
        info.update(
            goal_xy=None,
            goal_status=GoalStatus.NO_FRONTIER,
            invalid_action=True,
            local_curve={k: np.zeros(0) for k in CURVE_KEYS},
        )
        return self._observation(), 0.0, True, False, info

    def _goal_row(self, row: int) -> tuple[int, bool]:
        """``(row to drive to, invalid)``: ``row`` itself when it is a reachable frontier (in
        the valid-distance mask or not), else row 0 with ``invalid`` True."""
        dec = self.decision
        invalid = not (row < dec.n and np.isfinite(dec.distance_m[row]))
        if invalid:
            row = 0  # rows are sorted by distance: row 0 is the nearest reachable frontier
        return row, invalid

    def _drive_to_goal(self, goal_ij: tuple[int, int]) -> tuple[GoalStatus, dict[str, list]]:
        """Run up to ``K`` local steps towards the local policy's goal (at cell ``goal_ij``).

        Returns:
            ``(status, curve)``: how the drive ended and, per local step driven, the
            ``CURVE_KEYS`` values (step, explored m^2, coverage, path m, x m, y m).
        """
        cfg = self.config
        curve: dict[str, list[float]] = {k: [] for k in CURVE_KEYS}
        replanned_stuck = False
        for k in range(cfg.local_steps):
            if self.steps >= self.max_steps:
                return GoalStatus.OUT_OF_STEPS, curve
            occupied = self.grid.occupied
            trav = self._local_traversable(k, occupied)
            if k > 0 and k % cfg.replan_every == 0:
                self.local.replan(trav)
            cmd, replanned_stuck = self._local_command(trav, occupied, replanned_stuck)
            if cmd.status in _GIVE_UP:
                return GoalStatus(cmd.status), curve
            if cmd.status == Status.REACHED:
                if cfg.looks_around and self._is_frontier_near(goal_ij):
                    return self._look_around(goal_ij, curve, cfg.local_steps - k), curve
                return GoalStatus.REACHED, curve
            self._local_step(cmd, curve)
            if not self._is_frontier_near(goal_ij):
                return GoalStatus.EXPLORED, curve
        return GoalStatus.BUDGET, curve

    def _look_around(
        self, goal_ij: tuple[int, int], curve: dict[str, list], steps: int
    ) -> GoalStatus:
        """At a reached goal, turn in place towards the unknown cells next to it for at most
        ``steps`` local steps, until they are known (:attr:`GoalStatus.EXPLORED`).

        Stops with :attr:`GoalStatus.REACHED` (the goal is then blacklisted) once their centroid
        lies in the middle half of the sensor's field of view and a scan from there left them
        unknown (a wall closer than the camera's minimum range, or an occlusion), or when no turn
        is safe; :attr:`GoalStatus.BUDGET` or :attr:`GoalStatus.OUT_OF_STEPS` when the local
        steps of the global step or of the episode run out first.
        """
        half_fov = 0.5 * self.config.range_sensor.fov
        for _ in range(steps):
            if self.steps >= self.max_steps:
                return GoalStatus.OUT_OF_STEPS
            point = self._unknown_near(goal_ij)
            if point is None:
                return GoalStatus.EXPLORED
            x, y, th = self.world.pose
            err = abs(float(wrap_angle(math.atan2(point[1] - y, point[0] - x) - th)))
            if err <= 0.5 * half_fov:
                return GoalStatus.REACHED
            cmd = self.local.look_command(self.world.pose, point, self.grid.occupied)
            if cmd.status != Status.MOVING:
                return GoalStatus.REACHED
            self._local_step(cmd, curve)
            if not self._is_frontier_near(goal_ij):
                return GoalStatus.EXPLORED
        return GoalStatus.BUDGET

    def _unknown_near(self, goal_ij: tuple[int, int]) -> tuple[float, float] | None:
        """World centroid (metres) of the unknown cells within 2 cells of the goal cell (the
        window of :meth:`_is_frontier_near`), or None when there are none."""
        i, j = goal_ij
        i0, j0 = max(i - 2, 0), max(j - 2, 0)
        win = self.grid.log_odds[i0 : i + 3, j0 : j + 3]
        ii, jj = np.nonzero(np.abs(win) <= KNOWN_THRESHOLD)
        if ii.size == 0:
            return None
        x, y = self.plan.cell_to_world(ii + i0, jj + j0)
        return float(np.mean(x)), float(np.mean(y))

    def _local_traversable(self, k: int, occupied: np.ndarray) -> np.ndarray:
        """The traversable map of local step ``k``: the first one sees the map the decision was
        made on (its map is reused), the later ones the newest map."""
        if k == 0:
            return self.decision.traversable
        return traversable_map(self.grid.free, occupied, self.inflation_m, self.plan.resolution)

    def _local_command(
        self, trav: np.ndarray, occupied: np.ndarray, replanned_stuck: bool
    ) -> tuple[LocalCommand, bool]:
        """The local policy's command from the current pose, and the updated replanned flag.

        A stuck or unreachable status gets one fresh replan (the stuck counter restarted) and a
        second try, unless the previous local step already had one (``replanned_stuck``) and
        the robot has not moved freely since; a moving command clears the flag.
        """
        cmd = self.local.command(self.world.pose, trav, occupied)
        if cmd.status in _GIVE_UP:
            if not replanned_stuck:
                self.local.replan(trav, reset_stuck=True)
                replanned_stuck = True
                cmd = self.local.command(self.world.pose, trav, occupied)
        elif cmd.status == Status.MOVING:
            replanned_stuck = False
        return cmd, replanned_stuck

    def _local_step(self, cmd: LocalCommand, curve: dict[str, list]) -> None:
        """Hold ``cmd`` for ``dt`` seconds, integrate one scan, and append the local step to
        the counters, the trajectory and ``curve``."""
        result = self.world.step(cmd.v, cmd.w)
        self.grid.integrate(self.world.scan(self._scan_rng), result.pose)
        self.steps += 1
        self.path_m += result.distance
        self.trajectory.append((result.pose[0], result.pose[1]))
        curve["step"].append(self.steps)
        curve["explored_m2"].append(self.grid.explored_area_m2())
        curve["coverage"].append(self.coverage())
        curve["path_m"].append(self.path_m)
        curve["x"].append(result.pose[0])
        curve["y"].append(result.pose[1])

    def _give_up_if_hopeless(
        self,
        goal_xy: tuple[float, float],
        goal_ij: tuple[int, int],
        status: GoalStatus,
        driven: float,
        new_m2: float,
    ) -> None:
        """Blacklist the goal (explore_lite's blacklist) when the robot cannot get to it
        (stuck, unreachable), cannot see past it once there (reached but still a frontier), or
        made no progress towards it during a whole global step (budget used up with less than
        ``NO_PROGRESS_M`` metres ``driven`` and ``NO_PROGRESS_M2`` m^2 ``new_m2`` mapped)."""
        idle = status == GoalStatus.BUDGET and driven < NO_PROGRESS_M and new_m2 < NO_PROGRESS_M2
        if (
            idle
            or status in (GoalStatus.STUCK, GoalStatus.UNREACHABLE)
            or (status == GoalStatus.REACHED and self._is_frontier_near(goal_ij))
        ):
            self.blacklist.append(goal_xy)

    def _is_frontier_near(self, goal_ij: tuple[int, int]) -> bool:
        """True while an unknown cell lies within 2 cells of the goal cell (its frontier is
        not explored yet)."""
        i, j = goal_ij
        win = self.grid.log_odds[max(i - 2, 0) : i + 3, max(j - 2, 0) : j + 3]
        return bool((np.abs(win) <= KNOWN_THRESHOLD).any())

    def coverage(self) -> float:
        """Explored and explorable over explorable, in [0, 1]."""
        return self.grid.coverage(self.plan)

    # -------------------------------------------------------------------------- decision
    def _decide(self) -> Decision:
        """Frontiers, their distances and entropy, and the valid-distance mask, timed."""
        clock = _Stopwatch()
        cfg, grid, plan = self.config, self.grid, self.plan
        res = plan.resolution
        trav = traversable_map(grid.free, grid.occupied, self.inflation_m, res)
        clock.lap("traversable")
        fmask = frontier_mask(grid, cfg.frontier_dilation_m)
        clusters = frontier_clusters(fmask, cfg.min_frontier_cells)
        clock.lap("frontiers")
        x, y, _ = self.world.pose
        dfield = geodesic_field(
            trav, world_to_fractional_ij(x, y, plan.origin, res), res, max_cells=cfg.max_cells
        )
        clock.lap("fmm")
        n = len(clusters)
        if n:
            sizes = np.array([c.size for c in clusters])
            cells = np.concatenate([c.cells for c in clusters])
            d = dfield.at_ij(cells)
            if self.blacklist:
                cx, cy = plan.cell_to_world(cells[:, 0], cells[:, 1])
                bl = np.asarray(self.blacklist)
                near = np.hypot(cx[:, None] - bl[None, :, 0], cy[:, None] - bl[None, :, 1])
                d[(near <= cfg.blacklist_radius_m).any(axis=1)] = np.inf
            starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
            # Per cluster: the reachable cell nearest the robot (its representative point when
            # none is reachable).
            dist = np.minimum.reduceat(d, starts)
            pos = np.array(
                [s + int(np.argmin(d[s : s + m])) for s, m in zip(starts, sizes, strict=True)]
            )
            goal = cells[pos]
            unreachable = ~np.isfinite(dist)
            goal[unreachable] = np.stack([c.point_ij for c in clusters])[unreachable]
            clock.lap("distances")
            info = frontier_entropy(grid, goal, cfg.r_info_m)
            clock.lap("entropy")
            order = np.lexsort((-info, dist))[:F_MAX]  # nearest first, ties: most information
            dist, info, goal, sizes = dist[order], info[order], goal[order], sizes[order]
            valid = valid_distance_mask(dist, cfg.delta_m)
        else:
            dist, info = np.zeros(0), np.zeros(0)
            goal, sizes, valid = np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(0, bool)
        gx, gy = plan.cell_to_world(goal[:, 0], goal[:, 1])
        clock.lap("mask")
        return Decision(
            dist,
            info,
            sizes * res,
            goal,
            np.stack([gx, gy], axis=1),
            valid,
            fmask,
            trav,
            dfield,
            n,
            clock.total_ms,
            clock.laps,
        )

    # ------------------------------------------------------------------------ observation
    def _observation(self) -> dict[str, np.ndarray]:
        t0 = time.perf_counter()
        cfg, dec = self.config, self.decision
        x, y, _ = self.world.pose
        nodes = np.zeros((N_MAX, len(NODE_FEATURES)), np.float32)
        node_mask = np.zeros(N_MAX, np.int8)
        xy = np.full((N_MAX, 2), np.nan)
        n = dec.n
        xy[:n] = dec.goal_xy
        nodes[:n, 2] = 1.0
        nodes[:n, 4] = dec.info_bits_m2 / (math.pi * cfg.r_info_m**2)
        node_mask[:n] = 1
        path = np.asarray(self.path_nodes[-P_MAX:])
        p = len(path)
        xy[F_MAX : F_MAX + p] = path
        xy[F_MAX + p - 1] = (x, y)
        nodes[F_MAX + p - 1, 3] = 1.0
        node_mask[F_MAX : F_MAX + p] = 1
        real = node_mask.astype(bool)
        nodes[real, 0] = (xy[real, 0] - x) / XY_SCALE_M
        nodes[real, 1] = (xy[real, 1] - y) / XY_SCALE_M
        edges = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        robot = F_MAX + p - 1
        geo = np.where(np.isfinite(dec.distance_m), dec.distance_m, UNREACHABLE_M)
        edges[robot, :n] = geo
        edges[:n, robot] = geo
        edges = np.where(np.isfinite(edges), np.minimum(edges, UNREACHABLE_M), UNREACHABLE_M)
        if cfg.map_channels:
            map_obs = critic_channels(  # == max_pool(full canvas, MAP_POOL), in one pass
                self.grid,
                self.plan.reachable,
                self.world.pose,
                np.asarray(self.trajectory),
                dec.frontier,
                pool=MAP_POOL,
            )
        else:
            map_obs = empty_map()
        self._map_ms = (time.perf_counter() - t0) * 1e3
        return {
            "map": map_obs.astype(np.float32, copy=False),
            "nodes": nodes,
            "node_mask": node_mask,
            "edges": edges.astype(np.float32),
            "action_mask": self.action_masks().astype(np.int8),
        }

    def _info(self) -> dict:
        dec = self.decision
        n = dec.n

        def pad(a: np.ndarray, fill: float) -> np.ndarray:
            out = np.full((F_MAX, *a.shape[1:]), fill, dtype=np.float64)
            out[:n] = a
            return out

        return {
            "action_mask": self.action_masks().astype(np.int8),
            "frontier_distance_m": pad(dec.distance_m, np.inf),
            "frontier_info": pad(dec.info_bits_m2, 0.0),
            "frontier_size_m": pad(dec.size_m, 0.0),
            "frontier_xy": pad(dec.goal_xy, 0.0),
            "n_frontiers": n,
            "coverage": self.coverage(),
            "explored_m2": self.grid.explored_area_m2(),
            "path_m": self.path_m,
            "steps": self.steps,
            "global_steps": self.global_steps,
            "planning_ms": dec.state_ms,
            "map_ms": self._map_ms,
            "known_map": {
                "pose": tuple(float(v) for v in self.world.pose),
                "traversable": dec.traversable,
                "unknown": self.grid.unknown,
                "origin": self.grid.origin,
                "resolution": self.grid.resolution,
                "r_info_m": float(self.config.r_info_m),
            },
        }

    # ---------------------------------------------------------------------------- render
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .render import render_frame

        return render_frame(self.snapshot())

    def snapshot(self) -> dict:
        """What a picture of the current state needs (small: int8 map states and points)."""
        states = np.full(self.grid.shape, -1, np.int8)
        states[self.grid.free] = 0
        states[self.grid.occupied] = 1
        dec = self.decision
        return {
            "states": states,
            "extent": self.grid.extent,
            "trajectory": np.asarray(self.trajectory),
            "frontier_xy": dec.goal_xy.copy(),
            "valid": dec.valid.copy(),
            "goal_xy": self.last_goal_xy,
            "pose": self.world.pose,
            "coverage": self.coverage(),
            "steps": self.steps,
            "robot": self.config.robot,
        }


def _check_start(start, plan: FloorPlan) -> tuple[float, float, float]:
    """``options["start"]`` as an ``(x, y, theta)`` float tuple on the explorable free space of
    ``plan``, or a ValueError naming the pose and why (:func:`_start_numbers`,
    :func:`_off_explorable_space`). The footprint at the pose is checked by ``World.reset``."""
    pose = _start_numbers(start)
    problem = _off_explorable_space(plan, pose[0], pose[1])
    if problem is not None:
        raise ValueError(
            f"options['start'] {pose} is {problem} of plan {plan.name!r}; a start must lie on "
            "free space connected to the plan's start"
        )
    return pose


def _start_numbers(start) -> tuple[float, float, float]:
    """``start`` as an ``(x, y, theta)`` tuple of finite floats, or a ValueError."""
    try:
        pose = tuple(float(v) for v in start)
    except (TypeError, ValueError):
        raise ValueError(
            f"options['start'] must be a pose (x, y, theta) in metres and radians, got {start!r}"
        ) from None
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise ValueError(f"options['start'] must be 3 finite numbers (x, y, theta), got {start!r}")
    return pose  # type: ignore[return-value]


def _off_explorable_space(plan: FloorPlan, x: float, y: float) -> str | None:
    """Why the robot cannot start exploring ``plan`` at ``(x, y)`` (metres), or None.

    The centre must lie on a free cell outside every circle (:meth:`FloorPlan.obstacle_at`:
    not outside the map, not on an occupied or unknown cell, e.g. inside a thick wall, where the
    simulator has no wall to collide with) and in the plan's explorable region
    (:attr:`FloorPlan.reachable`, which the coverage counts): a free pocket cut off from the
    plan's start would explore nothing of it.
    """
    blocked = plan.obstacle_at(x, y)
    if blocked is not None:
        return blocked
    i, j = (int(v) for v in plan.world_to_cell(x, y))
    if not plan.reachable[i, j]:
        sx, sy = plan.start[:2]
        return f"on free cell ({i}, {j}), cut off from the plan's start ({sx:g}, {sy:g}) m"
    return None


#: Mixed into the generator seed of the random start poses (:func:`start_pose`).
START_SEED = 20_240_607


def start_pose(
    plan: FloorPlan, episode: int, config: ExplorationConfig | None = None
) -> tuple[float, float, float]:
    """The start pose of episode ``episode`` on ``plan``: the same for every policy and regime.

    Episode 0 starts at the plan's start; episode ``k >= 1`` at a seeded random pose: a cell
    where the robot can turn in place (the traversable map of the ground truth, inflated like the
    local policy's) in the connected region of the plan's start, and a uniform heading. The
    generator's seed is ``(START_SEED, k, CRC-32 of the plan's grid)``, so the pose depends on the
    plan and ``k`` only: the policies' episodes from it are paired.

    Args:
        plan: The floor plan.
        episode: Episode index, an integer >= 0.
        config: Gives the robot and the local policy's safety margin (default config if None).

    Raises:
        ValueError: ``episode`` is not an integer >= 0, or the robot fits nowhere on the plan.
    """
    if isinstance(episode, bool) or not isinstance(episode, int | np.integer) or episode < 0:
        raise ValueError(f"start_pose: episode must be an integer >= 0, got {episode!r}")
    if episode == 0:
        return tuple(float(v) for v in plan.start)  # type: ignore[return-value]
    cfg = config or ExplorationConfig()
    inflation = cfg.robot.radius + cfg.local.safety_margin_m
    trav = traversable_map(plan.free, plan.solid, inflation, plan.resolution) & plan.reachable
    labels, n = ndimage.label(trav)
    if n == 0:
        raise ValueError(f"plan {plan.name!r} has no cell where the robot fits")
    si, sj = plan.world_to_cell(plan.start[0], plan.start[1])
    label = int(labels[si, sj])
    if label == 0:  # the plan's start is off the inflated map: its largest region
        label = int(np.argmax(np.bincount(labels.ravel())[1:])) + 1
    ii, jj = np.nonzero(labels == label)
    crc = zlib.crc32(np.ascontiguousarray(plan.grid, dtype=np.int8).tobytes())
    rng = np.random.default_rng([START_SEED, int(episode), crc])
    k = int(rng.integers(ii.size))
    x, y = plan.cell_to_world(ii[k], jj[k])
    return float(x), float(y), float(rng.uniform(-np.pi, np.pi))


def step_budget(config: ExplorationConfig, plan: FloorPlan) -> int:
    """Local steps an episode on ``plan`` may take: ``config.max_steps`` or, if None, the
    :data:`STEP_BUDGETS` of the regime and the plan's size category."""
    return config.max_steps or STEP_BUDGETS[config.sensor][plan.size_category]


def make_config(**overrides) -> ExplorationConfig:
    """The default :class:`ExplorationConfig` with some fields replaced (names checked)."""
    allowed = set(ExplorationConfig.__dataclass_fields__)
    unknown = set(overrides) - allowed
    if unknown:
        raise ValueError(
            f"unknown ExplorationConfig fields {sorted(unknown)}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    return replace(ExplorationConfig(), **overrides)
