"""A waypoint guide for the short-range task: Fast Marching on the robot's own lidar map.

The short-range paper's policy is a local planner: a global planner hands it goals it can reach
without a map. :class:`ShortRangeNavEnv(guide="map") <cso_tutorial.navigation.complex_env.
ShortRangeNavEnv>` puts such a global planner in front of the policy, built only from what the
robot senses:

1. **Map.** A grid of ``cell``-metre cells over the box spanning the start and the goal plus
   ``margin`` metres, its cell edges on multiples of ``cell`` in the world (odometry) frame.
   Every lidar beam that returns before its maximum range marks the cell of its
   endpoint as an obstacle (odometry is exact in the simulator: the pose the goal bearing is
   computed from). Nothing else is known: unseen space counts as free (the freespace assumption of
   navigation in unknown terrain, as in Koenig and Likhachev's D* Lite, 2002).
2. **Plan.** Fast Marching from the goal (:func:`~cso_tutorial.planning.fmm.march` with a
   speed map: ``skfmm.travel_time``) over the cells farther than ``clearance`` from every marked
   cell, with a speed that rises from 0.05 to 1 over the next ``soft`` metres, so the path
   keeps to the middle of doors and corridors. Cells it cannot reach take the time of the
   nearest reached cell plus a steep penalty per metre, so a descent from anywhere leads into
   the reached region. The goal's own cell is always passable (and its
   3 x 3 cells when marks would close all its neighbours, which leaves the front nowhere to go).
3. **Replan** on the first update of an episode and then, at most every ``replan_every``
   updates (the robot moves at most 0.1 m per step), by one of two rules:

   * ``replan="marks"`` (``guide="map"``: every 10 updates at most): whenever new cells were
     marked.
   * ``replan="route"`` (``guide="map_route"``: every 20 updates at most, ``reach`` 0.45 m):
     only when a new mark lies within ``reach`` of the *route*, the cells of the descent from
     the robot to the goal. A mark farther than ``clearance + soft`` changes neither the speed
     nor the passability of any route cell, and with more obstacles no other path gets shorter,
     so the route stays (to the stencil of the Fast Marching update) the one a new plan would
     find; ``reach`` below that bound also lets pass the marks that only slow a route cell a
     little (a wall 0.45-0.65 m beside the route). The route is traced again, on the same field,
     when the robot strays more than 2 cells from it. The march itself stops at 1.5 times the
     robot's estimated travel time plus 2 s (``skfmm``'s narrow band: the times it computes are
     the full march's), and cells it leaves or cannot reach stay infinite; only when the robot
     stands in such a cell is the full field made (:meth:`MapGuide.plan`'s, for the same marks).
     Most new marks are walls away from the route: the gap follower makes about a third as many
     plans as with ``"marks"``, with the same success on validation episodes.
4. **Waypoint.** From the robot's cell, steepest descent over the 8 neighbours until the walk is
   ``carrot`` metres from the robot; that cell's centre is the waypoint (the goal itself once the
   walk reaches the goal's cell or the goal is within ``carrot``).

With the guide on, the observation's goal distance and bearing are the waypoint's: the policy, or
the scripted :class:`~cso_tutorial.navigation.baseline.GapFollower`, heads for the door that the
map says leads to the goal instead of at the wall between. Success is still judged on the goal.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from scipy import ndimage

from ..world.robots import PIONEER_3AT, PIONEER_LIDAR

#: Values of the envs' ``guide`` argument: the paper's goal, or :class:`MapGuide`'s waypoint with
#: its replanning rule (:data:`GUIDE_SETTINGS`).
GUIDES = ("none", "map", "map_route")
#: :class:`MapGuide`'s arguments for each guide (module text, step 3).
GUIDE_SETTINGS: dict[str, dict] = {
    "map": {"replan": "marks"},
    "map_route": {"replan": "route", "replan_every": 20, "reach": 0.45},
}
#: Values of :class:`MapGuide`'s ``replan``.
REPLANS = ("marks", "route")

#: The 8 neighbours of a cell, for the descent of the travel-time field.
_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
#: Travel time (seconds at speed 1 m/s) added per metre from the reached region to an unreached
#: cell: large, so the descent leaves an unreached cell by the shortest way.
_UNREACHED_PENALTY = 20.0


def _disk(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``(di, dj)`` of the cells whose centres lie within ``radius`` cells of a cell's."""
    k = int(math.floor(radius))
    di, dj = np.mgrid[-k : k + 1, -k : k + 1]
    inside = np.hypot(di, dj) <= radius
    return di[inside], dj[inside]


#: The tube around the route within which the robot may stray before the route is traced
#: again (``replan="route"``): cells within 2 cells of a route cell.
_TUBE_DISK = _disk(2.0)
#: No cells (what :meth:`MapGuide._mark` returns when a scan marks nothing new).
_NONE = (np.zeros(0, dtype=int), np.zeros(0, dtype=int))


def _cell_index(
    origin: tuple[float, float], cell: float, shape: tuple[int, int], x: float, y: float
) -> tuple[int, int]:
    """The cell ``(i, j)`` of a grid (``shape``, ``cell``-metre cells, cell ``(0, 0)``'s corner
    at ``origin``) holding ``(x, y)``, clamped to the grid."""
    h, w = shape
    i = min(max(int(math.floor((y - origin[1]) / cell)), 0), h - 1)
    j = min(max(int(math.floor((x - origin[0]) / cell)), 0), w - 1)
    return i, j


def _walk(field: np.ndarray, i: int, j: int) -> Iterator[tuple[int, int]]:
    """The cells after ``(i, j)`` of the steepest descent of ``field`` over the 8 neighbours (the
    lowest lower neighbour, the first in :data:`_NEIGHBOURS` order among equals), until a cell
    with no lower neighbour."""
    h, w = field.shape
    while True:
        best, value = None, field[i, j]
        for di, dj in _NEIGHBOURS:
            a, b = i + di, j + dj
            if 0 <= a < h and 0 <= b < w and field[a, b] < value:
                best, value = (a, b), field[a, b]
        if best is None:
            return
        i, j = best
        yield best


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
    ox, oy = origin
    for i, j in _walk(field, *_cell_index(origin, cell, field.shape, x, y)):
        px, py = ox + (j + 0.5) * cell, oy + (i + 0.5) * cell
        if math.hypot(px - x, py - y) >= carrot:
            return px, py
    return None


def scan_cells(guides: list[MapGuide], poses: np.ndarray, ranges: np.ndarray) -> None:
    """The cells the next scan of every guide marks, for all guides in one numpy pass.

    Each guide's next :meth:`MapGuide.update` at that pose uses these cells instead of computing
    them from its scan (:class:`~cso_tutorial.navigation.vec.BatchedNavVecEnv` calls this for
    the envs it steps: a few numpy calls for all envs instead of a dozen per env). The endpoints
    are those :meth:`MapGuide.mark` computes, to the rounding of the robot heading's cosine.

    Args:
        guides: Guides with the same cell size.
        poses: ``(n, 3)`` robot poses ``(x, y, heading)``, one per guide.
        ranges: ``(n, beams)`` lidar ranges at those poses, metres.

    Raises:
        ValueError: Guides with different cell sizes, or arrays of other shapes.
    """
    n = len(guides)
    poses, ranges = np.asarray(poses, dtype=float), np.asarray(ranges, dtype=float)
    if n == 0:
        return
    c = guides[0].cell
    if any(g.cell != c for g in guides):
        raise ValueError("scan_cells needs guides with the same cell size")
    angles = guides[0].angles
    if poses.shape != (n, 3) or ranges.shape != (n, angles.size):
        raise ValueError(
            f"scan_cells needs poses ({n}, 3) and ranges ({n}, {angles.size}), "
            f"got {poses.shape} and {ranges.shape}"
        )
    x, y, th = poses.T
    off = PIONEER_3AT.lidar_offset
    a = th[:, None] + angles
    ex = (x + off * np.cos(th))[:, None] + ranges * np.cos(a)
    ey = (y + off * np.sin(th))[:, None] + ranges * np.sin(a)
    origin = np.array([g.origin for g in guides])
    shape = np.array([g.hits.shape for g in guides])
    i = np.floor((ey - origin[:, 1:2]) / c).astype(int)
    j = np.floor((ex - origin[:, 0:1]) / c).astype(int)
    ok = (ranges < PIONEER_LIDAR.range_max - 1e-6) & (i >= 0) & (j >= 0)
    ok &= (i < shape[:, 0:1]) & (j < shape[:, 1:2])
    for k, g in enumerate(guides):
        g._ahead = (tuple(poses[k]), i[k, ok[k]], j[k, ok[k]])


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
        replan: When to replan (module text, step 3): ``"marks"`` (any new mark) or
            ``"route"`` (a new mark near the route).
        reach: ``replan="route"``: how near the route a new mark must lie to count, metres
            (> 0; default ``clearance + soft``, the farthest a mark changes a cell's speed).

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
        replan: str = "marks",
        reach: float | None = None,
    ) -> None:
        for name, value in (("cell", cell), ("carrot", carrot), ("soft", soft), ("margin", margin)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0 metres, got {value!r}")
        if not (isinstance(clearance, int | float) and math.isfinite(clearance) and clearance >= 0):
            raise ValueError(f"clearance must be a finite number >= 0 metres, got {clearance!r}")
        if isinstance(replan_every, bool) or not isinstance(replan_every, int) or replan_every < 1:
            raise ValueError(f"replan_every must be an int >= 1, got {replan_every!r}")
        if not isinstance(replan, str) or replan not in REPLANS:
            raise ValueError(f"replan must be one of {REPLANS}, got {replan!r}")
        self.replan = replan
        if reach is None:
            reach = clearance + soft
        if not (isinstance(reach, int | float) and math.isfinite(reach) and reach > 0):
            raise ValueError(f"reach must be a finite number > 0 metres, got {reach!r}")
        self.reach = float(reach)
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
        self._phi: np.ndarray | None = None  # the goal's signed distance (per episode)
        self._ahead: tuple | None = None  # the next scan's cells, from scan_cells
        self._complete_field = True  # False: a _plan_near field (a band, no spreading)
        self._inputs_of_plan: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        # replan="route": the route's cells (cell -> place along it), its corridor (cells within
        # clearance + soft of it), the marks at the last plan, whether a new mark hit the corridor
        self._route: dict[tuple[int, int], int] = {}
        self._cells: list[tuple[int, int]] = []
        self._corridor = np.zeros((0, 0), dtype=bool)
        self._tube = np.zeros((0, 0), dtype=bool)
        self._planned = np.zeros((0, 0), dtype=bool)
        self._blocked = False
        self._disk = _disk(self.reach / self.cell)  # the corridor's cells around a route cell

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
        self._phi = None
        self._route, self._cells, self._blocked = {}, [], False
        self._ahead = None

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
        return len(self._mark(pose, ranges)[0])

    def _mark(
        self, pose: tuple[float, float, float], ranges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`mark`, returning the rows and columns of the cells newly marked."""
        ahead, self._ahead = self._ahead, None
        if ahead is not None and ahead[0] == tuple(pose):  # from scan_cells
            return self._mark_cells(ahead[1], ahead[2])
        x, y, th = pose
        ranges = np.asarray(ranges, dtype=float)
        hit = ranges < PIONEER_LIDAR.range_max - 1e-6
        if not hit.any():
            return _NONE
        off = PIONEER_3AT.lidar_offset
        a, r = th + self.angles[hit], ranges[hit]
        ex = x + off * math.cos(th) + r * np.cos(a)
        ey = y + off * math.sin(th) + r * np.sin(a)
        i = np.floor((ey - self.origin[1]) / self.cell).astype(int)
        j = np.floor((ex - self.origin[0]) / self.cell).astype(int)
        h, w = self.hits.shape
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        return self._mark_cells(i[inside], j[inside])

    def _mark_cells(self, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mark cells ``(i, j)`` (inside the map); the rows and columns of those new."""
        new = ~self.hits[i, j]
        if not new.any():
            return _NONE
        i, j = i[new], j[new]  # a cell twice in one scan is marked (and returned) twice
        self.hits[i, j] = True
        self._stale = True
        return i, j

    def update(self, pose: tuple[float, float, float], ranges: np.ndarray) -> tuple[float, float]:
        """Mark the scan, replan if due (module text, step 3) and return the waypoint ``(x, y)``."""
        new = self._mark(pose, ranges)
        self._since += 1
        x, y = pose[0], pose[1]
        if self.replan == "marks":
            if self.field is None or (self._stale and self._since >= self.replan_every):
                self.plan()
            return self.waypoint(x, y)
        if self.field is not None and len(new[0]) and self._corridor[new].any():
            self._blocked = True
        if self.field is None or (self._blocked and self._since >= self.replan_every):
            self._plan_near(x, y)
            self._trace(x, y)
        elif not self._tube[self.cell_of(x, y)]:
            self._trace(x, y)  # strayed from the route: trace it again on the same field
        return self._along_route(x, y)

    def _trace(self, x: float, y: float) -> None:
        """The route from ``(x, y)`` on the current field, its corridor and tube, and whether a
        mark made since the plan lies in the corridor (``replan="route"``)."""
        start = self.cell_of(x, y)
        if not math.isfinite(self.field[start]):
            self._complete()
        cells = [start, *_walk(self.field, *start)]
        self._cells, self._route = cells, {c: k for k, c in enumerate(cells)}
        rows, cols = np.array(cells).T
        self._corridor = self._near(rows, cols, self._disk)
        self._tube = self._near(rows, cols, _TUBE_DISK)
        self._blocked = bool((self._corridor & self.hits & ~self._planned).any())

    def _near(self, rows: np.ndarray, cols: np.ndarray, disk: tuple) -> np.ndarray:
        """The map's cells within a disk (``(di, dj)`` offsets) of any cell ``(rows, cols)``."""
        h, w = self.hits.shape
        i = (rows[:, None] + disk[0]).ravel()
        j = (cols[:, None] + disk[1]).ravel()
        keep = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        out = np.zeros((h, w), dtype=bool)
        out[i[keep], j[keep]] = True
        return out

    def _along_route(self, x: float, y: float) -> tuple[float, float]:
        """:meth:`waypoint`, read off the traced route when the robot is on it (the cells
        :func:`descend` walks from there)."""
        gx, gy = self.goal
        if math.hypot(gx - x, gy - y) <= self.carrot:
            return self.goal
        cell = self.cell_of(x, y)
        at = self._route.get(cell)
        if at is None:
            if not math.isfinite(self.field[cell]):
                self._complete()
            return self.waypoint(x, y)
        cells = self._cells
        for k in range(at + 1, len(cells)):
            px, py = self.centre(*cells[k])
            if math.hypot(px - x, py - y) >= self.carrot:
                return px, py
        return self.goal

    def plan(self) -> None:
        """Compute the travel-time field to the goal on the current map (module text, step 2)."""
        self._set_field(self._fill(self._march(*self._inputs())), complete=True)

    def _plan_near(self, x: float, y: float) -> None:
        """:meth:`plan` for ``replan="route"``, from the robot at ``(x, y)``: the march stops
        at a travel time well past the robot's (:meth:`_band`) and the cells it leaves, and
        those it cannot reach, are infinite. A descent from a finite cell never enters an
        infinite one; from an infinite one, :meth:`_complete` first makes :meth:`plan`'s field
        (the marks of this plan, the march to the end, the reached region's values spread)."""
        inputs = self._inputs()
        band = self._band(x, y)
        field = self._march(*inputs, narrow=band)
        self._set_field(field, complete=False)
        self._inputs_of_plan = inputs

    def _band(self, x: float, y: float) -> float:
        """Travel time at which :meth:`_plan_near` stops: 1.5 times the robot's estimated
        travel time to the goal plus 2 s (the last field's value at the robot, or the straight
        distance at 1 m/s on the first plan; new marks only lengthen paths)."""
        i, j = self.cell_of(x, y)
        last = self.field[i, j] if self.field is not None else math.inf
        if not math.isfinite(last):
            last = math.hypot(self.goal[0] - x, self.goal[1] - y)
        return 1.5 * float(last) + 2.0

    def _complete(self) -> None:
        """Replace a :meth:`_plan_near` field by :meth:`plan`'s for the same marks."""
        if not self._complete_field:
            field = self._fill(self._march(*self._inputs_of_plan))
            self.field, self._complete_field = field, True

    def _inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(phi, passable, speed)`` of a march on the current marks (module text, step 2)."""
        c = self.cell
        free = ndimage.distance_transform_edt(~self.hits) * c
        passable = free > self.clearance
        gi, gj = self.cell_of(*self.goal)
        passable[gi, gj] = True
        speed = np.clip((free - self.clearance) / self.soft, 0.05, 1.0)
        if self._phi is None:  # the same every plan of an episode
            h, w = self.hits.shape
            cx = self.origin[0] + (np.arange(w) + 0.5) * c
            cy = self.origin[1] + (np.arange(h) + 0.5) * c
            phi = np.hypot(cx[None, :] - self.goal[0], cy[:, None] - self.goal[1]) - 0.5 * c
            phi[gi, gj] = min(phi[gi, gj], -1e-3)
            self._phi = phi
        return self._phi, passable, speed

    def _march(
        self, phi: np.ndarray, passable: np.ndarray, speed: np.ndarray, narrow: float = 0.0
    ) -> np.ndarray:
        """Travel times from the goal over the passable cells (``narrow`` > 0: only up to that
        time, :func:`~cso_tutorial.planning.fmm.march`), infinite where the front did not
        arrive."""
        from ..planning.fmm import march  # on first use: importing planning costs scipy.signal

        c = self.cell
        try:
            return march(phi, passable, c, speed=speed, narrow=narrow)
        except ValueError:
            # every neighbour of the goal's cell is masked (marked cells within ``clearance`` of
            # all of them), so the front has no zero contour to start from: open the goal's
            # 3 x 3 cells (the goal keeps 0.40 m clearance to real obstacles) and march again
            gi, gj = self.cell_of(*self.goal)
            passable = passable.copy()
            passable[max(gi - 1, 0) : gi + 2, max(gj - 1, 0) : gj + 2] = True
            return march(phi, passable, c, speed=speed, narrow=narrow)

    def _fill(self, field: np.ndarray) -> np.ndarray:
        """``field`` with each unreached cell given the time of the nearest reached cell plus
        :data:`_UNREACHED_PENALTY` per metre between them."""
        reached = np.isfinite(field)
        if reached.all():
            return field
        gap, (ii, jj) = ndimage.distance_transform_edt(~reached, return_indices=True)
        return field[ii, jj] + gap * self.cell * _UNREACHED_PENALTY

    def _set_field(self, field: np.ndarray, complete: bool) -> None:
        """Install a new plan's field (and count it)."""
        self.field, self._complete_field = field, complete
        self.plans += 1
        self._stale, self._since = False, 0
        if self.replan == "route":  # the next update traces the route on this field
            self._planned = self.hits.copy()
            self._route, self._cells = {}, []
            self._corridor = np.zeros_like(self.hits)
            self._tube = np.zeros_like(self.hits)

    def waypoint(self, x: float, y: float) -> tuple[float, float]:
        """The point ``carrot`` metres down the field from ``(x, y)``, or the goal (step 4)."""
        gx, gy = self.goal
        if self.field is None or math.hypot(gx - x, gy - y) <= self.carrot:
            return self.goal
        point = descend(self.field, self.origin, self.cell, x, y, self.carrot)
        return self.goal if point is None else point
