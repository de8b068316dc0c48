"""One global step of exploration: drive to the chosen frontier, map on the way, decide again.

An :class:`Explorer` is an episode in progress: its config, the ground-truth plan, a world that
moves the robot and scans (the pymunk :class:`~cso_tutorial.world.sim.World` in the env, the
decision model's :class:`~cso_tutorial.world.kinematic.KinematicWorld`) and the
:class:`~.state.EpisodeState`. The env and the decision model each hold one, so both run the
same global step. :meth:`Explorer.step` runs these named steps, in order:

1. :func:`check_action`: the action must be an integer row of ``Discrete(F_MAX)`` (raises
   before anything changes);
2. :meth:`~Explorer.goal_row`: a padded or unreachable row falls back to row 0;
3. :meth:`~Explorer.drive_to_goal`: up to ``K`` local steps, ending with a :class:`GoalStatus`;
   in each, :meth:`~Explorer.local_command` picks the command and :meth:`~Explorer.local_step`
   drives and maps;
4. :meth:`~Explorer.give_up_if_hopeless`: blacklist a goal the robot cannot get to;
5. the reward, the next decision (:meth:`~Explorer.decide`) and the episode end.

Two behaviours are on in the depth regime only (``ExplorationConfig.looks_around``): a
look-around at a reached goal whose frontier is still unknown (:meth:`~Explorer.look_around`),
and a spin in place when no frontier is valid (:meth:`~Explorer.spin_for_frontiers`, e.g. a
start facing a wall closer than the camera's 0.3 m).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from enum import StrEnum

import numpy as np

from ..mapping.occupancy import KNOWN_THRESHOLD
from ..planning.fmm import traversable_map
from ..planning.local_policy import LocalCommand, Status
from ..world.floorplan import FloorPlan
from ..world.sim import wrap_angle
from .config import ExplorationConfig
from .decision import Decision, decide
from .observation import F_MAX
from .robot import drive_and_map
from .state import EpisodeState

#: A global step that drives less than this (m) and maps less than NO_PROGRESS_M2 (m^2) made no
#: progress: its goal is blacklisted.
NO_PROGRESS_M = 0.1
NO_PROGRESS_M2 = 0.1
#: Keys of ``info["local_curve"]``: one value per local step of the global step.
CURVE_KEYS = ("step", "explored_m2", "coverage", "path_m", "x", "y")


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


def check_action(action) -> int:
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
        raise ValueError(f"ExplorationEnv.step: action {row} is out of range; allowed: {allowed}")
    return row


class Explorer:
    """An exploration episode in progress, advanced one global step at a time.

    Args:
        config: The env's settings.
        plan: The ground truth (its explorable region is what the coverage counts).
        world: Moves the robot and scans: ``pose``, ``step(v, w)``, ``scan(rng)``.
        state: The episode state; the explorer changes it in place.
        scan_rng: Generator of the sensor noise (None: noise-free scans).
        refresh_every: Local steps between two traversable maps of a drive (1: every local
            step, as the env; the first local step reads the decision's map).
        reachable_cells: The number of ``plan.reachable`` cells, cached (None: the coverage is
            :meth:`OccupancyGrid.coverage <cso_tutorial.mapping.occupancy.OccupancyGrid.coverage>`,
            which counts them every time and checks the shapes).
    """

    def __init__(
        self,
        config: ExplorationConfig,
        plan: FloorPlan,
        world,
        state: EpisodeState,
        scan_rng: np.random.Generator | None = None,
        refresh_every: int = 1,
        reachable_cells: float | None = None,
    ) -> None:
        self.config, self.plan, self.world, self.state = config, plan, world, state
        self.scan_rng = scan_rng
        self.refresh_every = refresh_every
        self.reachable_cells = reachable_cells
        self._trav: np.ndarray | None = None

    # -------------------------------------------------------------------------- queries
    def coverage(self) -> float:
        """Explored and explorable over explorable, in [0, 1]."""
        grid = self.state.grid
        if self.reachable_cells is None:
            return grid.coverage(self.plan)
        known = np.abs(grid.log_odds) > KNOWN_THRESHOLD
        return float(np.count_nonzero(known & self.plan.reachable)) / self.reachable_cells

    def decide(self) -> Decision:
        """The decision at the robot's pose on the current map (:func:`~.decision.decide`)."""
        st = self.state
        return decide(
            self.config, st.grid, self.plan, self.world.pose, st.inflation_m, st.blacklist
        )

    # ---------------------------------------------------------------------- global step
    def step(self, action, observe: Callable[[], dict], describe: Callable[[], dict]):
        """One global step: drive to frontier row ``action`` for up to ``K`` local steps.

        Returns ``(observe(), reward, terminated, truncated, info)``, ``info`` being
        ``describe()`` (called first) with the step's ``goal_xy``, ``goal_status``,
        ``invalid_action`` and ``local_curve``. Raises as :func:`check_action`.
        """
        st, cfg = self.state, self.config
        row = check_action(action)
        if not np.isfinite(st.decision.distance_m).any():
            return self._step_after_end(observe, describe)
        row, invalid = self.goal_row(row)
        dec = st.decision
        goal_xy = (float(dec.goal_xy[row, 0]), float(dec.goal_xy[row, 1]))
        goal_ij = (int(dec.goal_ij[row, 0]), int(dec.goal_ij[row, 1]))
        st.last_goal_xy = goal_xy
        explored0, path0, steps0 = st.grid.explored_area_m2(), st.path_m, st.steps
        st.local.set_goal(goal_xy, dec.traversable)
        status, curve = self.drive_to_goal(goal_ij)
        new_m2 = st.grid.explored_area_m2() - explored0
        driven = st.path_m - path0
        self.give_up_if_hopeless(goal_xy, goal_ij, status, driven, new_m2)
        st.global_steps += 1
        pose = self.world.pose
        st.path_nodes.append((pose[0], pose[1]))
        st.decision = self.decide()
        if cfg.looks_around and not st.decision.valid.any():
            self.spin_for_frontiers(curve)
        reward = self.reward(explored0, path0, steps0)
        coverage = self.coverage()
        terminated = bool(coverage >= cfg.coverage_goal or not st.decision.valid.any())
        truncated = bool(not terminated and st.steps >= st.max_steps)
        info = describe()
        info.update(
            goal_xy=goal_xy,
            goal_status=status,
            invalid_action=invalid,
            local_curve={k: np.asarray(v) for k, v in curve.items()},
        )
        return observe(), float(reward), terminated, truncated, info

    def _step_after_end(self, observe, describe):
        """The step of an episode with no reachable frontier left: nothing moves, reward 0,
        terminated, ``goal_status`` :attr:`GoalStatus.NO_FRONTIER`."""
        info = describe()
        info.update(
            goal_xy=None,
            goal_status=GoalStatus.NO_FRONTIER,
            invalid_action=True,
            local_curve={k: np.zeros(0) for k in CURVE_KEYS},
        )
        return observe(), 0.0, True, False, info

    def reward(self, explored0: float, path0: float, steps0: int) -> float:
        """The global step's reward (``config.reward``), from the explored area (m^2), path (m)
        and local steps at its start."""
        cfg, st = self.config, self.state
        if cfg.reward == "time":
            return -(st.steps - steps0) / cfg.local_steps
        new_m2 = st.grid.explored_area_m2() - explored0
        return cfg.area_reward_per_m2 * new_m2 - cfg.path_cost_per_m * (st.path_m - path0)

    def goal_row(self, row: int) -> tuple[int, bool]:
        """``(row to drive to, invalid)``: ``row`` itself when it is a reachable frontier (in
        the valid-distance mask or not), else row 0 with ``invalid`` True."""
        dec = self.state.decision
        invalid = not (row < dec.n and np.isfinite(dec.distance_m[row]))
        if invalid:
            row = 0  # rows are sorted by distance: row 0 is the nearest reachable frontier
        return row, invalid

    def start_spin(self) -> dict[str, np.ndarray] | None:
        """At the episode's start: when the regime looks around and the first decision has no
        valid frontier, :meth:`spin_for_frontiers`, and return its ``local_curve`` (row 0: the
        first scan); else None."""
        st = self.state
        if not (self.config.looks_around and not st.decision.valid.any()):
            return None
        pose = st.start
        curve = {
            "step": [0],
            "explored_m2": [st.grid.explored_area_m2()],
            "coverage": [self.coverage()],
            "path_m": [0.0],
            "x": [pose[0]],
            "y": [pose[1]],
        }
        self.spin_for_frontiers(curve)
        return {k: np.asarray(v) for k, v in curve.items()}

    def spin_for_frontiers(self, curve: dict[str, list]) -> None:
        """With no valid frontier, turn in place for at most one full turn, deciding again
        after every local step, until a valid frontier appears (the look-around; a forward
        camera that starts facing a wall closer than its minimum range sees nothing at all).
        The local steps go to ``curve``; the episode's step budget is respected."""
        cfg, st = self.config, self.state
        turn = cfg.robot.w_max * cfg.dt
        for _ in range(math.ceil(2 * math.pi / turn)):
            if st.decision.valid.any() or st.steps >= st.max_steps:
                return
            x, y, th = self.world.pose
            left = (x + math.cos(th + 0.5 * math.pi), y + math.sin(th + 0.5 * math.pi))
            cmd = st.local.look_command(self.world.pose, left, st.grid.occupied)
            if cmd.status != Status.MOVING:
                return
            self.local_step(cmd, curve)
            st.decision = self.decide()

    # ---------------------------------------------------------------------------- drive
    def drive_to_goal(self, goal_ij: tuple[int, int]) -> tuple[GoalStatus, dict[str, list]]:
        """Run up to ``K`` local steps towards the local policy's goal (at cell ``goal_ij``).

        Returns:
            ``(status, curve)``: how the drive ended and, per local step driven, the
            ``CURVE_KEYS`` values (step, explored m^2, coverage, path m, x m, y m).
        """
        cfg, st = self.config, self.state
        curve: dict[str, list[float]] = {k: [] for k in CURVE_KEYS}
        replanned_stuck = False
        for k in range(cfg.local_steps):
            if st.steps >= st.max_steps:
                return GoalStatus.OUT_OF_STEPS, curve
            occupied = st.grid.occupied
            trav = self.local_traversable(k, occupied)
            if k > 0 and k % cfg.replan_every == 0:
                st.local.replan(trav)
            cmd, replanned_stuck = self.local_command(trav, occupied, replanned_stuck)
            if cmd.status in _GIVE_UP:
                return GoalStatus(cmd.status), curve
            if cmd.status == Status.REACHED:
                if cfg.looks_around and st.is_frontier_near(goal_ij):
                    return self.look_around(goal_ij, curve, cfg.local_steps - k), curve
                return GoalStatus.REACHED, curve
            self.local_step(cmd, curve)
            if not st.is_frontier_near(goal_ij):
                return GoalStatus.EXPLORED, curve
        return GoalStatus.BUDGET, curve

    def look_around(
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
        st = self.state
        half_fov = 0.5 * self.config.range_sensor.fov
        for _ in range(steps):
            if st.steps >= st.max_steps:
                return GoalStatus.OUT_OF_STEPS
            point = st.unknown_near(goal_ij, self.plan)
            if point is None:
                return GoalStatus.EXPLORED
            x, y, th = self.world.pose
            err = abs(float(wrap_angle(math.atan2(point[1] - y, point[0] - x) - th)))
            if err <= 0.5 * half_fov:
                return GoalStatus.REACHED
            cmd = st.local.look_command(self.world.pose, point, st.grid.occupied)
            if cmd.status != Status.MOVING:
                return GoalStatus.REACHED
            self.local_step(cmd, curve)
            if not st.is_frontier_near(goal_ij):
                return GoalStatus.EXPLORED
        return GoalStatus.BUDGET

    def local_traversable(self, k: int, occupied: np.ndarray) -> np.ndarray:
        """The traversable map of local step ``k``: the decision's at the first one, rebuilt
        from the newest grid every ``refresh_every`` local steps (kept in between)."""
        st = self.state
        if k == 0 or self._trav is None:
            self._trav = st.decision.traversable
        if k > 0 and k % self.refresh_every == 0:
            self._trav = traversable_map(
                st.grid.free, occupied, st.inflation_m, self.plan.resolution
            )
        return self._trav

    def local_command(
        self, trav: np.ndarray, occupied: np.ndarray, replanned_stuck: bool
    ) -> tuple[LocalCommand, bool]:
        """The local policy's command from the current pose, and the updated replanned flag.

        A stuck or unreachable status gets one fresh replan (the stuck counter restarted) and a
        second try, unless the previous local step already had one (``replanned_stuck``) and
        the robot has not moved freely since; a moving command clears the flag.
        """
        local = self.state.local
        cmd = local.command(self.world.pose, trav, occupied)
        if cmd.status in _GIVE_UP:
            if not replanned_stuck:
                local.replan(trav, reset_stuck=True)
                replanned_stuck = True
                cmd = local.command(self.world.pose, trav, occupied)
        elif cmd.status == Status.MOVING:
            replanned_stuck = False
        return cmd, replanned_stuck

    def local_step(self, cmd: LocalCommand, curve: dict[str, list]) -> None:
        """Hold ``cmd`` for ``dt`` seconds, integrate one scan, and append the local step to
        the state and to ``curve``."""
        st = self.state
        result = drive_and_map(self.world, st, cmd.v, cmd.w, self.scan_rng)
        curve["step"].append(st.steps)
        curve["explored_m2"].append(st.grid.explored_area_m2())
        curve["coverage"].append(self.coverage())
        curve["path_m"].append(st.path_m)
        curve["x"].append(result.pose[0])
        curve["y"].append(result.pose[1])

    def give_up_if_hopeless(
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
        st = self.state
        idle = status == GoalStatus.BUDGET and driven < NO_PROGRESS_M and new_m2 < NO_PROGRESS_M2
        if (
            idle
            or status in (GoalStatus.STUCK, GoalStatus.UNREACHABLE)
            or (status == GoalStatus.REACHED and st.is_frontier_near(goal_ij))
        ):
            st.blacklist.append(goal_xy)
