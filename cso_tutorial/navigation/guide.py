"""A waypoint guide for the short-range task: Fast Marching on the robot's own lidar map.

The short-range paper's policy is a local planner: a global planner hands it goals it can reach
without a map. :class:`ShortRangeNavEnv(guide="map") <cso_tutorial.navigation.envs.
ShortRangeNavEnv>` puts such a global planner in front of the policy, built only from what the
robot senses:

1. **Map.** A grid of ``cell``-metre cells over the box spanning the start and the goal plus
   ``margin`` metres, its cell edges on multiples of ``cell`` in the world (odometry) frame.
   Every lidar beam that returns before its maximum range marks the cell of its
   endpoint as an obstacle (odometry is exact in the simulator: the pose the goal bearing is
   computed from). Nothing else is known: unseen space counts as free (the freespace assumption of
   navigation in unknown terrain, as in Koenig and Likhachev's D* Lite, 2002).
2. **Plan.** Fast Marching from the goal (``skfmm.travel_time``) over the cells farther than
   ``clearance`` from every marked cell, with a speed that rises from 0.05 to 1 over the next
   ``soft`` metres, so the path keeps to the middle of doors and corridors. Cells it cannot reach
   take the time of the nearest reached cell plus a steep penalty per metre, so a descent from
   anywhere leads into the reached region. The goal's own cell is always passable (and its
   3 x 3 cells when marks would close all its neighbours, which leaves the front nowhere to go).
3. **Replan** on the first update of an episode and then whenever new cells were marked, at most
   every ``replan_every`` updates (a plan costs about 2-3 ms on a 0.2 m grid; the robot moves at
   most 0.1 m per step).
4. **Waypoint.** From the robot's cell, steepest descent over the 8 neighbours until the walk is
   ``carrot`` metres from the robot; that cell's centre is the waypoint (the goal itself once the
   walk reaches the goal's cell or the goal is within ``carrot``).

With the guide on, the observation's goal distance and bearing are the waypoint's: the policy, or
the scripted :class:`~cso_tutorial.navigation.baseline.GapFollower`, heads for the door that the
map says leads to the goal instead of at the wall between. Success is still judged on the goal.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from ..world.robots import PIONEER_3AT, PIONEER_LIDAR

#: Values of the envs' ``guide`` argument: the paper's goal, or :class:`MapGuide`'s waypoint.
GUIDES = ("none", "map")

#: The 8 neighbours of a cell, for the descent of the travel-time field.
_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
#: Travel time (seconds at speed 1 m/s) added per metre from the reached region to an unreached
#: cell: large, so the descent leaves an unreached cell by the shortest way.
_UNREACHED_PENALTY = 20.0


def _cell_index(
    origin: tuple[float, float], cell: float, shape: tuple[int, int], x: float, y: float
) -> tuple[int, int]:
    """The cell ``(i, j)`` of a grid (``shape``, ``cell``-metre cells, cell ``(0, 0)``'s corner
    at ``origin``) holding ``(x, y)``, clamped to the grid."""
    h, w = shape
    i = min(max(int(math.floor((y - origin[1]) / cell)), 0), h - 1)
    j = min(max(int(math.floor((x - origin[0]) / cell)), 0), w - 1)
    return i, j


def descend(
    field: np.ndarray, origin: tuple[float, float], cell: float, x: float, y: float, carrot: float
) -> tuple[float, float] | None:
    """Walk down ``field`` from the point ``(x, y)`` until ``carrot`` metres from it.

    ``field`` is a grid of ``cell``-metre cells whose cell ``(0, 0)`` has its corner at
    ``origin`` (row ``i`` along y). The walk starts at the cell holding ``(x, y)`` (clamped to the
    grid) and moves to the lowest of the 8 neighbours while one is lower (steepest descent).

    Returns:
        The centre of the first cell of the walk at least ``carrot`` metres from ``(x, y)``, or
        None when the walk reaches a cell with no lower neighbour first (the field's minimum:
        the goal's cell).
    """
    h, w = field.shape
    ox, oy = origin
    i, j = _cell_index(origin, cell, (h, w), x, y)
    while True:
        best, value = None, field[i, j]
        for di, dj in _NEIGHBOURS:
            a, b = i + di, j + dj
            if 0 <= a < h and 0 <= b < w and field[a, b] < value:
                best, value = (a, b), field[a, b]
        if best is None:
            return None
        i, j = best
        px, py = ox + (j + 0.5) * cell, oy + (i + 0.5) * cell
        if math.hypot(px - x, py - y) >= carrot:
            return px, py


def check_guide(guide: object, where: str = "guide") -> str:
    """``guide`` if it is one of :data:`GUIDES`; ValueError naming ``where`` otherwise."""
    if not isinstance(guide, str) or guide not in GUIDES:
        raise ValueError(f"{where} must be one of {GUIDES}, got {guide!r}")
    return guide


class MapGuide:
    """The waypoint of a Fast Marching planner on the robot's own lidar hits (module text).

    Args:
        cell: Map cell side, metres (> 0).
        carrot: Distance of the waypoint along the planned path, metres (> 0).
        clearance: Cells closer than this to a marked cell are impassable, metres (>= 0; the
            robot's half width is 0.25 m).
        soft: Width of the slow band beyond ``clearance``, metres (> 0).
        replan_every: Fewest updates between two plans (>= 1).
        margin: Map extent beyond the box of start and goal, metres (> 0).

    Raises:
        ValueError: An argument outside the ranges above.
    """

    def __init__(
        self,
        cell: float = 0.2,
        carrot: float = 0.8,
        clearance: float = 0.25,
        soft: float = 0.4,
        replan_every: int = 10,
        margin: float = 4.0,
    ) -> None:
        for name, value in (("cell", cell), ("carrot", carrot), ("soft", soft), ("margin", margin)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0 metres, got {value!r}")
        if not (isinstance(clearance, int | float) and math.isfinite(clearance) and clearance >= 0):
            raise ValueError(f"clearance must be a finite number >= 0 metres, got {clearance!r}")
        if isinstance(replan_every, bool) or not isinstance(replan_every, int) or replan_every < 1:
            raise ValueError(f"replan_every must be an int >= 1, got {replan_every!r}")
        self.cell, self.carrot, self.clearance = float(cell), float(carrot), float(clearance)
        self.soft, self.replan_every, self.margin = float(soft), replan_every, float(margin)
        self.angles = PIONEER_LIDAR.angles()
        self.plans = 0  # plans made since construction (a counter for benchmarks and tests)
        self.origin = (0.0, 0.0)
        self.hits = np.zeros((0, 0), dtype=bool)
        self.goal = (0.0, 0.0)
        self.field: np.ndarray | None = None
        self._stale = True  # cells marked since the last plan
        self._since = 0  # updates since the last plan

    def reset(self, start: tuple[float, ...], goal: tuple[float, float]) -> None:
        """Forget the map and the plan: a new episode from ``start`` (x, y, ...) to ``goal``."""
        x, y = float(start[0]), float(start[1])
        gx, gy = float(goal[0]), float(goal[1])
        m, c = self.margin, self.cell
        x0 = math.floor((min(x, gx) - m) / c) * c  # cell edges on multiples of the cell size
        y0 = math.floor((min(y, gy) - m) / c) * c
        w = math.ceil((max(x, gx) + m - x0) / c)
        h = math.ceil((max(y, gy) + m - y0) / c)
        self.origin = (x0, y0)
        self.hits = np.zeros((h, w), dtype=bool)
        self.goal = (gx, gy)
        self.field = None
        self._stale, self._since = True, 0

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The map cell ``(i, j)`` holding ``(x, y)`` (clamped to the map)."""
        return _cell_index(self.origin, self.cell, self.hits.shape, x, y)

    def centre(self, i: int, j: int) -> tuple[float, float]:
        """World ``(x, y)`` of cell ``(i, j)``'s centre (or of arrays of cells)."""
        return (self.origin[0] + (j + 0.5) * self.cell, self.origin[1] + (i + 0.5) * self.cell)

    def mark(self, pose: tuple[float, float, float], ranges: np.ndarray) -> int:
        """Mark the endpoints of the beams of a scan taken at ``pose`` that hit something.

        Args:
            pose: Robot ``(x, y, heading)``, metres and radians.
            ranges: The lidar's ranges, metres (``PIONEER_LIDAR``'s beams).

        Returns:
            The number of cells newly marked (endpoints outside the map are dropped).
        """
        x, y, th = pose
        ranges = np.asarray(ranges, dtype=float)
        hit = ranges < PIONEER_LIDAR.range_max - 1e-6
        if not hit.any():
            return 0
        off = PIONEER_3AT.lidar_offset
        a, r = th + self.angles[hit], ranges[hit]
        ex = x + off * math.cos(th) + r * np.cos(a)
        ey = y + off * math.sin(th) + r * np.sin(a)
        i = np.floor((ey - self.origin[1]) / self.cell).astype(int)
        j = np.floor((ex - self.origin[0]) / self.cell).astype(int)
        h, w = self.hits.shape
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        i, j = i[inside], j[inside]
        new = int(np.count_nonzero(~self.hits[i, j]))
        if new:
            self.hits[i, j] = True
            self._stale = True
        return new

    def update(self, pose: tuple[float, float, float], ranges: np.ndarray) -> tuple[float, float]:
        """Mark the scan, replan if due (module text, step 3) and return the waypoint ``(x, y)``."""
        self.mark(pose, ranges)
        self._since += 1
        if self.field is None or (self._stale and self._since >= self.replan_every):
            self.plan()
        return self.waypoint(pose[0], pose[1])

    def plan(self) -> None:
        """Compute the travel-time field to the goal on the current map (module text, step 2)."""
        import skfmm

        h, w = self.hits.shape
        c = self.cell
        free = ndimage.distance_transform_edt(~self.hits) * c
        passable = free > self.clearance
        gi, gj = self.cell_of(*self.goal)
        passable[gi, gj] = True
        speed = np.clip((free - self.clearance) / self.soft, 0.05, 1.0)
        cx = self.origin[0] + (np.arange(w) + 0.5) * c
        cy = self.origin[1] + (np.arange(h) + 0.5) * c
        phi = np.hypot(cx[None, :] - self.goal[0], cy[:, None] - self.goal[1]) - 0.5 * c
        phi[gi, gj] = min(phi[gi, gj], -1e-3)
        try:
            time = skfmm.travel_time(np.ma.MaskedArray(phi, ~passable), speed, dx=c, order=1)
        except ValueError:
            # every neighbour of the goal's cell is masked (marked cells within ``clearance`` of
            # all of them), so the front has no zero contour to start from: open the goal's
            # 3 x 3 cells (the goal keeps 0.40 m clearance to real obstacles) and march again
            passable[max(gi - 1, 0) : gi + 2, max(gj - 1, 0) : gj + 2] = True
            time = skfmm.travel_time(np.ma.MaskedArray(phi, ~passable), speed, dx=c, order=1)
        field = np.where(passable, np.ma.filled(time, np.inf), np.inf)
        reached = np.isfinite(field)
        if not reached.all():
            gap, (ii, jj) = ndimage.distance_transform_edt(~reached, return_indices=True)
            field = field[ii, jj] + gap * c * _UNREACHED_PENALTY
        self.field = field
        self.plans += 1
        self._stale, self._since = False, 0

    def waypoint(self, x: float, y: float) -> tuple[float, float]:
        """The point ``carrot`` metres down the field from ``(x, y)``, or the goal (step 4)."""
        gx, gy = self.goal
        if self.field is None or math.hypot(gx - x, gy - y) <= self.carrot:
            return self.goal
        point = descend(self.field, self.origin, self.cell, x, y, self.carrot)
        return self.goal if point is None else point
