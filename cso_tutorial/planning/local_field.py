"""The local policy's distance-to-goal field: computed by FMM towards the long-term goal, kept
while neither the map nor the goal changes, and read at the robot's position.

:class:`GoalField` is a part of :class:`~cso_tutorial.planning.local_policy.LocalPolicy` (one of
its bases), which sets the attributes it reads (``goal_xy``, ``field``, ``resolution``,
``origin``, ``config``) and the progress counters a replan restarts.
"""

from __future__ import annotations

import numpy as np

from .fmm import geodesic_distance, world_to_fractional_ij
from .local_safety import grid_cell
from .local_types import SNAP_CELLS


class GoalField:
    """The distance-to-goal field of a :class:`~cso_tutorial.planning.local_policy.LocalPolicy`:
    :meth:`replan` computes it, :meth:`distance_at` and :meth:`robot_distance` read it."""

    def replan(self, traversable: np.ndarray, reset_stuck: bool = False) -> None:
        """Recompute the distance-to-goal field on a (newer) traversable map.

        Args:
            traversable: The current traversable map.
            reset_stuck: Also restart the stuck counter (after a "stuck" status: the new field
                gets ``stuck_steps`` fresh steps). Periodic replans keep counting, so that
                replanning often cannot hide a robot that goes nowhere.
        """
        if self.goal_xy is None:
            raise ValueError("LocalPolicy.replan needs a goal: call set_goal first")
        src = world_to_fractional_ij(*self.goal_xy, self.origin, self.resolution)
        trav = np.asarray(traversable, dtype=bool)
        if not self._same_field(src, trav):
            self.field = geodesic_distance(
                trav, src, self.resolution, max_cells=self.config.max_cells
            )
            self._field_from = (
                src,
                self.resolution,
                self.config.max_cells,
                trav.copy(),
                self.field,
            )
        self._best_d = np.nan  # re-baselined by the next command (field values changed)
        if reset_stuck:
            self._no_progress = 0

    def _same_field(self, src: tuple[float, float], trav: np.ndarray) -> bool:
        """True when the current field was computed for source ``src`` on a traversable map equal
        to ``trav`` (and nobody replaced it since): a replan would compute the same field."""
        if self._field_from is None:
            return False
        old_src, res, max_cells, old_trav, field = self._field_from
        return (
            field is self.field
            and old_src == src
            and res == self.resolution
            and max_cells == self.config.max_cells
            and old_trav.shape == trav.shape
            and np.array_equal(old_trav, trav)
        )

    def distance_at(self, x: float, y: float) -> float:
        """Field value at a world point (the cell it lies in), metres; ``inf`` outside."""
        if self.field is None:
            return np.inf
        i, j = self._cell(x, y)
        h, w = self.field.shape
        return float(self.field[i, j]) if 0 <= i < h and 0 <= j < w else np.inf

    def robot_distance(self, x: float, y: float, traversable: np.ndarray) -> float:
        """Goal distance of a robot at ``(x, y)``: the field at its cell or, when that cell is
        off the traversable map (the robot grazed the dilation band), at the nearest traversable
        cell within ``SNAP_CELLS`` plus the straight hop to it; metres, ``inf`` if none."""
        assert self.field is not None
        i, j = self._cell(x, y)
        h, w = self.field.shape
        if 0 <= i < h and 0 <= j < w and traversable[i, j]:
            return float(self.field[i, j])
        i0, i1 = max(i - SNAP_CELLS, 0), min(i + SNAP_CELLS + 1, h)
        j0, j1 = max(j - SNAP_CELLS, 0), min(j + SNAP_CELLS + 1, w)
        if i0 >= i1 or j0 >= j1:
            return np.inf
        win = np.where(traversable[i0:i1, j0:j1], self.field[i0:i1, j0:j1], np.inf)
        ii, jj = np.mgrid[i0:i1, j0:j1]
        hop = np.hypot(
            self.origin[0] + (jj + 0.5) * self.resolution - x,
            self.origin[1] + (ii + 0.5) * self.resolution - y,
        )
        return float(np.min(win + hop))

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        """The cell ``(i, j)`` of the world point ``(x, y)`` (:func:`.local_safety.grid_cell`)."""
        return grid_cell(x, y, self.origin, self.resolution)
