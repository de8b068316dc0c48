"""The local policy's short-term target: the cell of a small disc around the robot that
decreases the distance to the goal most per metre of straight travel, as in Active Neural SLAM
(``fmm_planner.get_short_term_goal``), and the point the robot steers at.

:class:`TargetPicker` is a part of :class:`~cso_tutorial.planning.local_policy.LocalPolicy` (one
of its bases), which sets the attributes it reads (the field, the goal, the grid's frame, the
tunables and the disc of :func:`disc_offsets`).
"""

from __future__ import annotations

import math

import numpy as np

from .local_safety import grid_cell
from .local_types import SNAP_CELLS


def disc_offsets(radius_cells: float) -> np.ndarray:
    """``(K, 2)`` cell offsets ``(di, dj)`` within ``radius_cells`` of a cell, itself excluded."""
    r = radius_cells
    R = int(math.ceil(r))
    di, dj = np.mgrid[-R : R + 1, -R : R + 1]
    keep = (di * di + dj * dj <= r * r) & ((di != 0) | (dj != 0))
    return np.stack([di[keep], dj[keep]], axis=1)


class TargetPicker:
    """Short-term targets of a :class:`~cso_tutorial.planning.local_policy.LocalPolicy`:
    :meth:`short_term_target` and the aim point (:meth:`_aim`)."""

    def short_term_target(
        self, pose: tuple[float, float, float], traversable: np.ndarray
    ) -> tuple[float, float] | None:
        """The disc cell that decreases the goal distance most per metre of straight travel.

        Candidates are traversable cells with a finite distance and a straight line of sight
        through traversable cells (the first ``SNAP_CELLS`` cells next to the robot excepted, so
        that a robot that grazed the dilation band finds its way back). Returns world ``(x, y)``,
        or None when no candidate decreases the distance.

        Three steps: the candidate cells of the disc (:meth:`_disc_candidates`), their line of
        sight from the robot (:meth:`_visible`), and the best score (:meth:`_best_target`).
        """
        assert self.field is not None
        x, y = pose[0], pose[1]
        d_robot = self.robot_distance(x, y, traversable)
        if not np.isfinite(d_robot):
            return None
        cells, d = self._disc_candidates(x, y, traversable)
        if len(cells) == 0:
            return None
        cx = self.origin[0] + (cells[:, 1] + 0.5) * self.resolution
        cy = self.origin[1] + (cells[:, 0] + 0.5) * self.resolution
        dist = np.hypot(cx - x, cy - y)
        visible = self._visible(x, y, cx, cy, dist, traversable)
        score = np.where(visible, (d_robot - d) / np.maximum(dist, 1e-9), -np.inf)
        k = self._best_target(score, dist)
        if k is None:
            return None
        return float(cx[k]), float(cy[k])

    def _disc_candidates(
        self, x: float, y: float, traversable: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The disc cells around the robot at ``(x, y)`` (metres) inside the grid, traversable
        and with a finite field value: ``(K, 2)`` cells ``(i, j)`` and their ``(K,)`` goal
        distances, metres."""
        ri, rj = grid_cell(x, y, self.origin, self.resolution)
        h, w = self.field.shape
        cells = self._disc + (ri, rj)
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        cells = cells[inside]
        d = self.field[cells[:, 0], cells[:, 1]]
        ok = np.isfinite(d) & traversable[cells[:, 0], cells[:, 1]]
        return cells[ok], d[ok]

    def _visible(
        self,
        x: float,
        y: float,
        cx: np.ndarray,
        cy: np.ndarray,
        dist: np.ndarray,
        traversable: np.ndarray,
    ) -> np.ndarray:
        """``(K,)`` bool: the straight segment from the robot ``(x, y)`` to each candidate centre
        ``(cx, cy)`` (metres, ``dist`` long) crosses only traversable cells, sampled every half
        cell; samples within ``SNAP_CELLS`` cells of the robot are exempt."""
        h, w = self.field.shape
        n = max(2, int(math.ceil(self.config.stg_radius_m / (0.5 * self.resolution))))
        t = np.linspace(0.0, 1.0, n)[None, :]
        si = np.floor((y + t * (cy - y)[:, None] - self.origin[1]) / self.resolution)
        sj = np.floor((x + t * (cx - x)[:, None] - self.origin[0]) / self.resolution)
        si = np.clip(si.astype(np.int64), 0, h - 1)
        sj = np.clip(sj.astype(np.int64), 0, w - 1)
        near = t * dist[:, None] <= SNAP_CELLS * self.resolution
        return (traversable[si, sj] | near).all(axis=1)

    def _best_target(self, score: np.ndarray, dist: np.ndarray) -> int | None:
        """Index of the best-scoring candidate (metres of goal distance gained per metre of
        travel), or None when none gains anything."""
        # Prefer targets at least half the disc away: a cell next to the robot has as good a
        # ratio but makes it turn on the spot for a few centimetres of progress.
        far = dist >= 0.5 * self.config.stg_radius_m
        if (score[far] > 0).any():
            score = np.where(far, score, -np.inf)
        k = int(np.argmax(score))
        if score[k] <= 0:
            return None
        return k

    def _aim(
        self,
        target: tuple[float, float],
        x: float,
        y: float,
        d_robot: float,
        traversable: np.ndarray,
    ) -> tuple[float, float]:
        """The point to steer at, metres: the goal itself when it lies in the disc, is still
        traversable and ``d_robot`` (the robot's goal distance, metres) says it is in sight;
        else the short-term ``target``."""
        cfg = self.config
        gx, gy = self.goal_xy
        gi, gj = grid_cell(gx, gy, self.origin, self.resolution)
        h, w_ = traversable.shape
        goal_ok = 0 <= gi < h and 0 <= gj < w_ and bool(traversable[gi, gj])
        if (
            goal_ok
            and math.hypot(gx - x, gy - y) <= cfg.stg_radius_m
            and d_robot <= cfg.stg_radius_m * 1.2
        ):
            return gx, gy
        return target
