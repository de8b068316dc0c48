"""The state of an exploration episode: the known map, the local policy, the counters, the paths.

:class:`EpisodeState` is everything an episode changes besides the robot's pose (which its
world holds): the occupancy grid, the FMM local policy (its goal and distance field), the
current :class:`~.decision.Decision`, the local-step and global-step counters, the path length,
the trajectory, the explored path's nodes and the blacklisted goals. The env
(:class:`~.env.ExplorationEnv`) starts one per episode; the decision-level model
(:class:`~.decision_model.DecisionModel`) runs on a :meth:`~EpisodeState.copy`, so a lookahead
never changes the env, and a field added here is copied (or shared) by decision, not by accident.

:func:`state_view` makes the read-only attributes through which the env and the model show
their state's fields (``env.grid``, ``env.steps``, ...).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace

import numpy as np

from ..mapping.occupancy import KNOWN_THRESHOLD, OccupancyGrid
from ..planning.local_policy import LocalPolicy
from ..world.floorplan import FloorPlan
from .decision import Decision, private_copy


@dataclass
class EpisodeState:
    """One episode's maps, counters and paths (lengths in metres).

    Attributes:
        grid: The log-odds occupancy grid built from the scans so far.
        local: The FMM local policy (its goal, distance field and stuck counter).
        max_steps: The episode's local-step budget.
        start: The start pose ``(x, y, theta)``.
        decision: The current global decision (None until the first one is made).
        steps: Local steps so far.
        path_m: Metres driven so far.
        global_steps: Global steps (decisions executed) so far.
        trajectory: ``(x, y)`` after every local step, the start first.
        path_nodes: ``(x, y)`` after every global step, the start first (the observation's
            explored-path nodes).
        blacklist: Goals ``(x, y)`` given up on (their frontier cells are unreachable).
        last_goal_xy: The goal of the last global step (None before the first).
    """

    grid: OccupancyGrid
    local: LocalPolicy
    max_steps: int
    start: tuple[float, float, float]
    decision: Decision | None = None
    steps: int = 0
    path_m: float = 0.0
    global_steps: int = 0
    trajectory: list[tuple[float, float]] = field(default_factory=list)
    path_nodes: list[tuple[float, float]] = field(default_factory=list)
    blacklist: list[tuple[float, float]] = field(default_factory=list)
    last_goal_xy: tuple[float, float] | None = None

    @classmethod
    def begin(
        cls,
        grid: OccupancyGrid,
        local: LocalPolicy,
        max_steps: int,
        start: tuple[float, float, float],
    ) -> EpisodeState:
        """The state at ``start``, before any step: the trajectory and the path at the start."""
        here = (start[0], start[1])
        return cls(grid, local, max_steps, start, trajectory=[here], path_nodes=[here])

    @property
    def inflation_m(self) -> float:
        """The local policy's obstacle inflation, metres (the traversable maps')."""
        return self.local.inflation_m

    def copy(self) -> EpisodeState:
        """An independent copy of what a drive changes: the grid, the local policy (a shallow
        copy: its field is replaced, never modified), the lists, and the decision (its
        distance field with its own cache). The counters are numbers; the start is shared."""
        return replace(
            self,
            grid=self.grid.copy(),
            local=copy.copy(self.local),
            decision=None if self.decision is None else private_copy(self.decision),
            trajectory=list(self.trajectory),
            path_nodes=list(self.path_nodes),
            blacklist=list(self.blacklist),
        )

    # ----------------------------------------------------------- the map around a goal
    def is_frontier_near(self, goal_ij: tuple[int, int]) -> bool:
        """True while an unknown cell lies within 2 cells of the goal cell (its frontier is
        not explored yet)."""
        i, j = goal_ij
        win = self.grid.log_odds[max(i - 2, 0) : i + 3, max(j - 2, 0) : j + 3]
        return bool((np.abs(win) <= KNOWN_THRESHOLD).any())

    def unknown_near(self, goal_ij: tuple[int, int], plan: FloorPlan) -> tuple[float, float] | None:
        """World centroid (metres; cell centres of ``plan``) of the unknown cells within 2
        cells of the goal cell (the window of :meth:`is_frontier_near`), or None when there
        are none."""
        i, j = goal_ij
        i0, j0 = max(i - 2, 0), max(j - 2, 0)
        win = self.grid.log_odds[i0 : i + 3, j0 : j + 3]
        ii, jj = np.nonzero(np.abs(win) <= KNOWN_THRESHOLD)
        if ii.size == 0:
            return None
        x, y = plan.cell_to_world(ii + i0, jj + j0)
        return float(np.mean(x)), float(np.mean(y))


def state_view(name: str) -> property:
    """A read-only attribute that reads field ``name`` of the owner's ``state`` (an
    AttributeError while the owner has none, before the env's first reset)."""

    def get(self):
        state = self.state
        if state is None:
            raise AttributeError(f"{type(self).__name__}.{name}: no episode yet (reset first)")
        return getattr(state, name)

    return property(get, doc=f"The episode state's ``{name}`` (:class:`EpisodeState`).")


class StateViews:
    """The episode state's fields as read-only attributes of the class that holds the state in
    ``self.state`` (the env and the decision model)."""

    grid = state_view("grid")
    local = state_view("local")
    inflation_m = state_view("inflation_m")
    max_steps = state_view("max_steps")
    start = state_view("start")
    steps = state_view("steps")
    path_m = state_view("path_m")
    global_steps = state_view("global_steps")
    trajectory = state_view("trajectory")
    path_nodes = state_view("path_nodes")
    blacklist = state_view("blacklist")
    last_goal_xy = state_view("last_goal_xy")
