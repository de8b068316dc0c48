"""The exploration env's settings: :class:`ExplorationConfig`, the regimes and the step budgets.

Two regimes (``ExplorationConfig.sensor``, :data:`REGIMES`): ``"lidar"``, the CSO paper's real
robot (a 360-degree YDLIDAR X2L, 8 m; exactly the behaviour before the depth regime existed),
and ``"depth"``, our stand-in for the paper's simulated experiments and the comparison regime:
the default (:data:`DEFAULT_SENSOR`) of every config, trainer and command, the same everywhere,
and checked in one place (:func:`check_sensor`). The paper's supplement does not name the sensor
of its simulated runs; the methods it compares with (Active Neural SLAM, NeuralCoMapping) map
from an egocentric depth camera, and the LIMO carries one: here its ORBBEC Dabai as a
67.9-degree, 0.3 to 3.0 m fan 0.1 m ahead of the centre. With the narrow view the goal choice
matters, and two behaviours are on in the depth regime only (each can be set by hand): a
look-around at a reached goal whose frontier is still unknown, and a spin in place when no frontier
is valid (e.g. a start facing a wall closer than 0.3 m); see
:mod:`~cso_tutorial.exploration.drive`. In both regimes the local policy's ``robust_turns`` are
on (a robot wedged at a wall end turns the long way round, or one way until it can drive clear,
instead of swinging back and forth on the spot).
Budgets: :data:`STEP_BUDGETS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..mapping.entropy import R_INFO_M
from ..mapping.frontiers import MIN_CLUSTER_CELLS, OBSTACLE_DILATION_M
from ..planning.local_policy import LocalPolicyConfig
from ..world.floorplan import FloorPlan
from ..world.robots import LIMO, ORBBEC_DABAI, YDLIDAR_X2L, LidarSpec, RobotSpec

#: The rewards ``ExplorationConfig.reward`` may name (see the env's Rewards section).
REWARDS = ("area", "time")
#: The exploration regimes, the values of ``ExplorationConfig.sensor``: which range sensor maps.
REGIMES = {
    "lidar": "the CSO paper's real robot: a 360-degree YDLIDAR X2L, 0.12 to 8 m",
    "depth": "a stand-in for the CSO paper's simulated experiments (whose sensor it does not "
    "name): egocentric depth, as Active Neural SLAM and NeuralCoMapping map, from the LIMO's "
    "ORBBEC Dabai as a 67.9-degree fan, 0.3 to 3.0 m",
}
#: The regime of every config, trainer, command and evaluation that is not given one: the
#: comparison regime of the CSO paper's simulated experiments, that of the shipped checkpoints.
DEFAULT_SENSOR = "depth"
#: The regime of a stored run or result that records none: runs before the depth regime existed.
LEGACY_SENSOR = "lidar"


def check_sensor(sensor, name: str = "sensor") -> str:
    """``sensor`` if it names a regime (:data:`REGIMES`); ``name`` names it in the error.

    Raises:
        ValueError: ``<name> must be one of lidar, depth, got ...``.
    """
    if not isinstance(sensor, str) or sensor not in REGIMES:
        raise ValueError(f"{name} must be one of {', '.join(REGIMES)}, got {sensor!r}")
    return sensor


#: Local-step budget per episode when none is given, by regime and size category. The depth
#: budgets leave Greedy-Info at least 1.5 times the local steps it needed to reach 95 % on the
#: validation split from 3 start poses per scene (at most 151, 501, 1238 and 2606 steps on
#: small, middle, large and super-large scenes; every episode got there).
STEP_BUDGETS = {
    "lidar": {"small": 500, "middle": 1000, "large": 2000, "super-large": 3000},
    "depth": {"small": 500, "middle": 1000, "large": 2000, "super-large": 4000},
}
#: The lidar regime's budgets.
STEP_BUDGET = STEP_BUDGETS["lidar"]


@dataclass(frozen=True)
class ExplorationConfig:
    """Settings of :class:`~.env.ExplorationEnv`; every length in metres, time in seconds.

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
    sensor: str = DEFAULT_SENSOR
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
        check_sensor(self.sensor, "ExplorationConfig.sensor")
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
