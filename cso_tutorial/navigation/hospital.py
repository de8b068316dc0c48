"""Hospital-like floor plans for the short-range navigation task (the short-range paper, Fig. 1).

The paper trains in Gazebo's hospital world: long corridors, wards with beds, furniture and standing
people. This module draws such scenes on a :class:`~cso_tutorial.world.FloorPlan` (5 cm cells):

1. An outer rectangle of ``14-22 x 10-14 m`` with a corridor (``1.8-2.6 m`` wide) along its long
   side; sometimes a second, perpendicular corridor splits one side.
2. The bands on both sides of the corridor are cut into wards ``3-5 m`` wide; every ward has a door
   (``1.0-1.4 m``) onto the corridor and some neighbouring wards share a door.
3. Wards get hospital beds (``0.9 x 2.0 m``) head against the back wall, ``>= 0.8 m`` apart, a
   bedside table at each head, chairs; a ward may instead be a waiting room with benches. The
   corridor gets carts and benches flush against its walls.
4. People are static circles (``FloorPlan.circles``, radius ``0.18-0.25 m``) standing beside beds
   and near the corridor walls, never in door openings.

The grid, walls and doors are :class:`~cso_tutorial.world.generate.Layout`'s, shared with the
office generator (wider ward doors: ``DOOR_WIDTH``, ``DOOR_MARGIN``).
:func:`nav_masks` turns a plan into what an episode sampler needs: clearance (circles included),
start and goal cells, and connected components of the space the robot body fits through.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..world.floorplan import FREE, OCCUPIED, FloorPlan
from ..world.generate import RESOLUTION, WALL, Layout, metres_to_cells

SIZE_X = (14.0, 22.0)  # outer width range, m
SIZE_Y = (10.0, 14.0)  # outer height range, m
CORRIDOR_WIDTH = (1.8, 2.6)  # m
WARD_WIDTH = (3.0, 5.0)  # m along the corridor
DOOR_WIDTH = (1.0, 1.4)  # m
BED = (0.9, 2.0)  # hospital bed width x length, m
BED_GAP = 0.8  # free space between beds, m
PERSON_RADIUS = (0.18, 0.25)  # m

#: Clearance (m, cell centre to nearest obstacle) a path cell needs: the robot's half width
#: (0.25 m) plus a margin. Start and goal cells must be in one component of such cells.
PASS_CLEARANCE = 0.35
#: Clearance of a start cell: the robot (circumradius 0.36 m) can turn in place and every beam of a
#: lidar 0.16 m ahead of the centre reads more than the 0.25 m collision distance.
START_CLEARANCE = 0.45
#: Clearance of a goal cell: the robot centre can get within the 0.40 m goal radius.
GOAL_CLEARANCE = 0.40


#: Cells of wall kept at each end of a ward door (wider than the office generator's 2 cells).
DOOR_MARGIN = 4
_WARD_DOOR = {"widths": DOOR_WIDTH, "margin": DOOR_MARGIN}


def _box(lay: Layout, i0: int, j0: int, h: int, w: int) -> bool:
    """Place an obstacle rectangle if its cells are free and off the door approaches.

    Returns:
        True if placed, False if it would leave the grid, overlap an obstacle or block a door
        (``lay.keepout``).
    """
    hh, ww = lay.grid.shape
    if i0 < 0 or j0 < 0 or i0 + h > hh or j0 + w > ww:
        return False
    zone = (slice(i0, i0 + h), slice(j0, j0 + w))
    if lay.keepout[zone].any() or (lay.grid[zone] != FREE).any():
        return False
    lay.grid[zone] = OCCUPIED
    return True


def _ward(lay: Layout, room: tuple[int, int, int, int], back_low: bool, people: list) -> None:
    """Furnish a ward: beds against the back wall (low rows if ``back_low``), tables, chairs.

    People standing beside beds are appended to ``people`` as ``(j, i, radius in m)``.
    """
    rng = lay.rng
    i0, j0, i1, j1 = room
    bw, bl = metres_to_cells(BED[0]), metres_to_cells(BED[1])
    gap = metres_to_cells(BED_GAP)
    if rng.random() < 0.2:  # waiting room: benches along the side walls, people sitting about
        for j in (j0, j1 - metres_to_cells(0.5)):
            length = metres_to_cells(rng.uniform(1.2, 2.0))
            a = int(rng.integers(i0 + gap, max(i0 + gap + 1, i1 - length - gap)))
            _box(lay, a, j, length, metres_to_cells(0.5))
    else:
        n_beds = max(1, int((j1 - j0 - gap) // (bw + gap)))
        n_beds = int(rng.integers(1, n_beds + 1))
        spare = (j1 - j0) - n_beds * bw - (n_beds - 1) * gap
        j = j0 + int(rng.integers(0, max(spare, 0) + 1))
        for _ in range(n_beds):
            bi = i0 if back_low else i1 - bl
            if _box(lay, bi, j, bl, bw):
                t = metres_to_cells(0.45)
                ti = i0 if back_low else i1 - t
                if j + bw + t <= j1 and rng.random() < 0.8:  # bedside table at the head
                    _box(lay, ti, j + bw, t, t)
                if rng.random() < 0.5:  # a visitor or nurse beside the bed
                    r = rng.uniform(*PERSON_RADIUS)
                    side = (
                        j - metres_to_cells(r + 0.05)
                        if rng.random() < 0.5
                        else j + bw + metres_to_cells(r + 0.05)
                    )
                    along = (
                        (bi + rng.uniform(0.3, 0.9) * bl)
                        if back_low
                        else (bi + rng.uniform(0.1, 0.7) * bl)
                    )
                    people.append((side, along, r))
            j += bw + gap
    for _ in range(int(rng.integers(0, 3))):  # chairs
        c = metres_to_cells(0.45)
        _box(lay, int(rng.integers(i0, i1 - c)), int(rng.integers(j0, j1 - c)), c, c)


def _corridor(lay: Layout) -> tuple[int, int]:
    """Step 1: the main corridor along the long side, between two walls.

    Returns:
        ``(c0, cw)``: the corridor occupies rows ``[c0, c0 + cw)``.
    """
    h, w = lay.grid.shape
    t = metres_to_cells(WALL)
    cw = metres_to_cells(lay.rng.uniform(*CORRIDOR_WIDTH))
    c0 = int(lay.rng.integers(int(0.35 * h), int(0.65 * h) - cw))
    lay.wall(c0 - t, t, c0, w - t)
    lay.wall(c0 + cw, t, c0 + cw + t, w - t)
    return c0, cw


def _wards(lay: Layout, c0: int, cw: int) -> list[tuple[tuple[int, int, int, int], bool]]:
    """Step 2: cut both bands beside the corridor into wards with doors, maybe a cross corridor.

    Every ward gets a door onto the corridor; a ward shares a door with its left neighbour with
    probability 0.3. A cross corridor (probability 0.35 per band) opens fully onto the main one.

    Returns:
        ``(room, back_low)`` per ward: its rectangle and whether its back wall is the low rows.
    """
    rng = lay.rng
    h, w = lay.grid.shape
    t = metres_to_cells(WALL)
    rooms: list[tuple[tuple[int, int, int, int], bool]] = []
    for lo, hi, below in ((t, c0 - t, True), (c0 + cw + t, h - t, False)):
        corridor_wall = (c0 - t, c0) if below else (c0 + cw, c0 + cw + t)
        j = t
        cross = rng.random() < 0.35  # a perpendicular corridor somewhere along this band
        cross_at = int(rng.integers(w // 4, 3 * w // 4)) if cross else -1
        prev_wall = None
        while j < w - t:
            if cross and j <= cross_at < j + metres_to_cells(WARD_WIDTH[1]):
                width = cw
                rooms_here = False
            else:
                width = metres_to_cells(rng.uniform(*WARD_WIDTH))
                rooms_here = True
            j1 = min(j + width, w - t)
            if w - t - j1 < metres_to_cells(WARD_WIDTH[0]):  # last ward takes the rest
                j1 = w - t
            if rooms_here:
                rooms.append(((lo, j, hi, j1), below))
                lay.door(corridor_wall[0], j, corridor_wall[1], j1, True, **_WARD_DOOR)
                if prev_wall is not None and rng.random() < 0.3:
                    lay.door(lo, prev_wall, hi, prev_wall + t, False, **_WARD_DOOR)
            else:  # the cross corridor opens fully onto the main corridor
                lay.grid[corridor_wall[0] : corridor_wall[1], j:j1] = FREE
            if j1 < w - t:
                lay.wall(lo, j1, hi, j1 + t)
                prev_wall = j1 if rooms_here else None
            j = j1 + t
    return rooms


def _furnish_corridor(lay: Layout, c0: int, cw: int, people: list) -> None:
    """Step 3b: carts and benches flush against the corridor walls, people near the walls."""
    rng = lay.rng
    w = lay.grid.shape[1]
    t = metres_to_cells(WALL)
    for _ in range(int(rng.integers(1, 5))):
        length = metres_to_cells(rng.uniform(0.6, 1.4))
        depth = metres_to_cells(rng.uniform(0.4, 0.55))
        on_low = rng.random() < 0.5
        ci = c0 if on_low else c0 + cw - depth
        _box(lay, ci, int(rng.integers(t, w - t - length)), depth, length)
    for _ in range(int(rng.integers(1, 4))):
        r = rng.uniform(*PERSON_RADIUS)
        off = metres_to_cells(r + rng.uniform(0.05, 0.3))
        ci = c0 + off if rng.random() < 0.5 else c0 + cw - off
        people.append((float(rng.integers(t, w - t)), float(ci), r))


def _people_circles(lay: Layout, people: list) -> np.ndarray:
    """Step 4: people as ``(N, 3)`` circles ``(x, y, r)`` in metres.

    People on the grid's edge or in a door approach are dropped, and so are those standing inside
    furniture or walls (a circle needs its radius of free space around its centre).
    """
    h, w = lay.grid.shape
    res = RESOLUTION
    circles = []
    for pj, pi, r in people:
        x, y = (pj + 0.5) * res, (pi + 0.5) * res
        i, j = int(pi), int(pj)
        if not (0 <= i < h and 0 <= j < w) or lay.keepout[i, j]:
            continue
        circles.append((x, y, r))
    circles_arr = np.array(circles, dtype=float).reshape(-1, 3)
    if len(circles_arr):
        clear = ndimage.distance_transform_edt(lay.grid == FREE) * res
        ii, jj = (circles_arr[:, 1] / res).astype(int), (circles_arr[:, 0] / res).astype(int)
        circles_arr = circles_arr[clear[ii, jj] >= circles_arr[:, 2]]
    return circles_arr


def generate_hospital(seed: int) -> FloorPlan:
    """A hospital-like floor plan, identical for the same seed (the steps of the module text).

    Args:
        seed: Any non-negative integer.

    Returns:
        A :class:`FloorPlan` at 5 cm resolution, origin ``(0, 0)``, people in ``circles``, named
        ``"hospital-<seed>"``.

    Raises:
        ValueError: ``seed`` is negative.
    """
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    rng = np.random.default_rng([int(seed), 7001])
    h, w = metres_to_cells(rng.uniform(*SIZE_Y)), metres_to_cells(rng.uniform(*SIZE_X))
    lay = Layout(h, w, rng)  # lay.keepout collects door approaches: no furniture there
    c0, cw = _corridor(lay)
    rooms = _wards(lay, c0, cw)
    people: list[tuple[float, float, float]] = []  # (j, i, radius in m) while drawing
    for room, below in rooms:
        _ward(lay, room, back_low=below, people=people)
    _furnish_corridor(lay, c0, cw, people)
    circles = _people_circles(lay, people)
    return FloorPlan(lay.grid, RESOLUTION, (0.0, 0.0), circles=circles, name=f"hospital-{seed}")


def solid_with_circles(plan: FloorPlan) -> np.ndarray:
    """The plan's solid mask with its circles rasterised (cells whose centre lies inside one)."""
    solid = plan.solid.copy()
    if len(plan.circles) == 0:
        return solid
    h, w = solid.shape
    res = plan.resolution
    for cx, cy, r in plan.circles:
        i0, j0 = plan.world_to_cell(cx - r, cy - r)
        i1, j1 = plan.world_to_cell(cx + r, cy + r)
        i0, j0, i1, j1 = max(int(i0), 0), max(int(j0), 0), min(int(i1) + 1, h), min(int(j1) + 1, w)
        if i0 >= i1 or j0 >= j1:
            continue
        ys = plan.origin[1] + (np.arange(i0, i1) + 0.5) * res
        xs = plan.origin[0] + (np.arange(j0, j1) + 0.5) * res
        inside = (xs[None, :] - cx) ** 2 + (ys[:, None] - cy) ** 2 <= r * r
        solid[i0:i1, j0:j1] |= inside
    return solid


@dataclass(frozen=True, eq=False)
class NavMasks:
    """What an episode sampler needs from a plan.

    Attributes:
        clearance: ``(H, W)`` metres from each cell centre to the nearest obstacle cell centre,
            walls, furniture and circles included (0 on obstacles).
        component: ``(H, W)`` int labels of 4-connected cells with clearance >= ``PASS_CLEARANCE``
            (0 elsewhere): two cells with the same label are joined by a path the robot fits.
        start_cells: ``(N, 2)`` int ``(i, j)`` cells with clearance >= ``START_CLEARANCE``.
        goal_ok: ``(H, W)`` bool, clearance >= ``GOAL_CLEARANCE`` and inside a component.
        coarse: Cells per side of a coarse block (``COARSE`` = 4, i.e. 0.2 m at 5 cm).
        coarse_label: ``(H // coarse, W // coarse)`` the largest component label in each block
            (0 where the block has no path cell): the grid on which
            :func:`geodesic_from` runs the Fast Marching Method.
    """

    clearance: np.ndarray
    component: np.ndarray
    start_cells: np.ndarray
    goal_ok: np.ndarray
    coarse: int
    coarse_label: np.ndarray


#: Fine cells per coarse block for geodesic distances (0.2 m blocks at 5 cm cells).
COARSE = 4


def nav_masks(plan: FloorPlan) -> NavMasks:
    """Clearance, connectivity and start/goal candidates of ``plan`` (see :class:`NavMasks`)."""
    free = ~solid_with_circles(plan)
    clearance = ndimage.distance_transform_edt(free) * plan.resolution
    component, _ = ndimage.label(clearance >= PASS_CLEARANCE)
    component = component.astype(np.int32)
    start_cells = np.argwhere(clearance >= START_CLEARANCE)
    goal_ok = (clearance >= GOAL_CLEARANCE) & (component > 0)
    f = COARSE
    h, w = component.shape[0] // f, component.shape[1] // f
    coarse_label = component[: h * f, : w * f].reshape(h, f, w, f).max(axis=(1, 3))
    return NavMasks(clearance, component, start_cells, goal_ok, f, coarse_label)


def geodesic_from(plan: FloorPlan, masks: NavMasks, x: float, y: float) -> np.ndarray:
    """Geodesic distance (metres) from ``(x, y)`` to every coarse block of its component.

    First-order Fast Marching (:func:`~cso_tutorial.planning.fmm.march`) on the coarse grid of
    blocks holding a path cell of the start's component; the source is a 0.1 m disc around the
    point (a one-cell source is biased). Blocks of other components are ``inf``. Accurate to about
    one block (0.2 m); about 0.6 ms on a 20 x 14 m plan.
    """
    from ..planning.fmm import march  # on first use: importing planning costs scipy.signal

    i, j = plan.world_to_cell(x, y)
    label = masks.component[int(i), int(j)]
    if label == 0:
        raise ValueError(f"({x:.2f}, {y:.2f}) m is not on a path cell of {plan.name!r}")
    f = masks.coarse
    trav = masks.coarse_label == label
    h, w = trav.shape
    size = plan.resolution * f
    cx = plan.origin[0] + (np.arange(w) + 0.5) * size
    cy = plan.origin[1] + (np.arange(h) + 0.5) * size
    r0 = 0.1
    phi = np.hypot(cx[None, :] - x, cy[:, None] - y) - r0
    ci, cj = min(int(i) // f, h - 1), min(int(j) // f, w - 1)
    trav[ci, cj] = True
    phi[ci, cj] = min(phi[ci, cj], -1e-3)
    return march(phi, trav, size) + r0
