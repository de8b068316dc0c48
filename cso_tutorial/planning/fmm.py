"""Geodesic distance on an occupancy grid with the Fast Marching Method (scikit-fmm).

The geodesic distance ``D(x)`` from a source ``s`` is the length of the shortest path from ``s``
to ``x`` that stays on traversable cells; it solves the eikonal equation::

    |grad D(x)| = 1  on traversable cells,   D = 0 at the source,

which FMM (Sethian, 1996) solves in ``O(n log n)`` for ``n`` cells. This module builds the
traversable map (known free cells, known obstacles dilated by the robot radius) and runs
``skfmm.distance`` on it. Pitfalls handled here (from scikit-fmm's documentation and issue tracker):

* obstacles are passed as a **masked array**; cells the front never reaches come back masked
  with data 0, so results are read with ``.filled(np.inf)``: unreachable is ``inf``, never 0;
* the source is seeded as a **small disc** ``phi = |x - s| - r0`` around the exact (sub-cell)
  source point, not a single cell, and ``D = skfmm_distance + r0``;
* ``order=1`` (``order=2`` has known numerical failures on masked grids).

:func:`march` is that masked first-order call on its own (distances, or travel times under a
speed map), for callers that build their own zero contour: the navigation package's geodesic
blocks and its map guide march through it.

Cost follows the explored region, not the full grid: the front only runs on the bounding box of
the traversable cells plus a ``margin_cells`` border (exact: everything outside is masked anyway),
and when that box still has more than ``max_cells`` cells it is **coarsened** by the smallest
integer factor ``k`` that fits (a coarse cell is traversable when any of its ``k x k`` fine cells
is; the robot-radius dilation makes obstacle bands at least ``2 r / res + 1`` cells thick, so this
cannot open a path through a wall). The coarse field is copied back to every fine cell of a block
and fine non-traversable cells are set to ``inf``, so callers always get a full-resolution field.
"""

from __future__ import annotations

import math

import numpy as np
import skfmm
from scipy import signal

from ..mapping.disc import disc_mask

#: Default radius of the seed disc around the source, in cells.
SEED_RADIUS_CELLS = 4.0
#: Cells this close to the source (in cells of the grid FMM runs on) are always passable.
CORE_RADIUS_CELLS = 1.5
#: Stand-in for ``inf`` while interpolating (metres; far beyond any map).
_BIG = 1e9
#: Default largest number of cells one FMM call runs on before the grid is coarsened.
MAX_CELLS = 40_000


def traversable_map(
    free: np.ndarray, occupied: np.ndarray, robot_radius_m: float, resolution: float
) -> np.ndarray:
    """Cells the robot centre may occupy: known free and farther than the radius from obstacles.

    Args:
        free: ``(H, W)`` bool, known-free cells.
        occupied: ``(H, W)`` bool, known obstacle cells.
        robot_radius_m: Dilation radius in metres (the circumscribed radius lets the robot turn in
            place anywhere on the result).
        resolution: Cell size in metres.

    Returns:
        ``(H, W)`` bool; a cell is traversable when it is free and no occupied cell centre lies
        within ``robot_radius_m + resolution`` of its centre: then every point of the cell is at
        least ``robot_radius_m`` from every occupied cell's face (half a cell for the face, half
        a cell for the point's offset in its cell; exact for axis-aligned walls). Unknown cells
        are not traversable.
    """
    free = np.asarray(free, dtype=bool)
    occupied = np.asarray(occupied, dtype=bool)
    if free.shape != occupied.shape:
        raise ValueError(f"free {free.shape} and occupied {occupied.shape} must have one shape")
    if robot_radius_m < 0 or resolution <= 0:
        raise ValueError(
            f"robot_radius_m must be >= 0 and resolution > 0, got {robot_radius_m}, {resolution}"
        )
    radius = robot_radius_m / resolution + 1.0
    out = free & ~occupied
    rows, cols = np.flatnonzero(out.any(axis=1)), np.flatnonzero(out.any(axis=0))
    if rows.size == 0 or not occupied.any():
        return out
    # Only obstacles within the radius of a free cell matter: work on that box.
    r = int(math.floor(radius))
    h, w = free.shape
    i0, i1 = max(rows[0] - r, 0), min(rows[-1] + r + 1, h)
    j0, j1 = max(cols[0] - r, 0), min(cols[-1] + r + 1, w)
    occ = occupied[i0:i1, j0:j1]
    if occ.any():
        # Dilation as an FFT convolution with the disc: several times faster than
        # binary_dilation for the 4 to 6 cell radii used here; counts are integers, so > 0.5
        # is exact despite rounding.
        disc = disc_mask(radius).astype(np.float32)
        near = signal.fftconvolve(occ.astype(np.float32), disc, mode="same") > 0.5
        out[i0:i1, j0:j1] &= ~near
    return out


def world_to_fractional_ij(
    x: float, y: float, origin: tuple[float, float], resolution: float
) -> tuple[float, float]:
    """Continuous cell coordinates of a world point: cell ``(i, j)``'s centre is ``(i, j)``."""
    return ((y - origin[1]) / resolution - 0.5, (x - origin[0]) / resolution - 0.5)


def _snap_source(
    traversable: np.ndarray, source_ij: tuple[float, float], snap_radius_cells: float
) -> tuple[float, float, float] | None:
    """The source itself if its cell is traversable, else the nearest traversable cell centre
    within ``snap_radius_cells`` and the distance to it (cells); None if there is none."""
    h, w = traversable.shape
    si, sj = source_ij
    ci, cj = int(round(si)), int(round(sj))
    if 0 <= ci < h and 0 <= cj < w and traversable[ci, cj]:
        return si, sj, 0.0
    r = int(math.ceil(snap_radius_cells))
    i0, i1 = max(ci - r, 0), min(ci + r + 1, h)
    j0, j1 = max(cj - r, 0), min(cj + r + 1, w)
    if i0 >= i1 or j0 >= j1:
        return None
    ii, jj = np.nonzero(traversable[i0:i1, j0:j1])
    if ii.size == 0:
        return None
    d = np.hypot(ii + i0 - si, jj + j0 - sj)
    k = int(np.argmin(d))
    if d[k] > snap_radius_cells:
        return None
    return float(ii[k] + i0), float(jj[k] + j0), float(d[k])


def march(
    phi: np.ndarray,
    passable: np.ndarray,
    dx: float,
    *,
    speed: np.ndarray | None = None,
    narrow: float = 0.0,
) -> np.ndarray:
    """First-order Fast Marching from the zero contour of ``phi`` over the passable cells.

    One ``skfmm`` call on ``phi`` masked off the cells that are not passable (``order=1``; see
    the module text), read back with unreachable cells ``inf``.

    Args:
        phi: ``(H, W)`` float, negative inside the source and positive outside it; the front
            starts at its zero contour.
        passable: ``(H, W)`` bool, the cells the front may cross.
        dx: Cell size (metres).
        speed: ``(H, W)`` front speed (m/s): travel times (``skfmm.travel_time``) instead of
            distances (``skfmm.distance``, speed 1 everywhere) when given.
        narrow: When > 0, the front stops at this distance (or travel time) and the cells beyond
            are ``inf`` (scikit-fmm's narrow band; the values it does compute are those of the
            full march).

    Returns:
        ``(H, W)`` float64 distances from the zero contour (signed: negative inside it) or
        travel times (not signed), ``inf`` on the cells that are not passable or that the front
        did not reach.

    Raises:
        ValueError: ``phi`` has no zero contour among the passable cells (scikit-fmm's error;
            e.g. a source walled in by masked cells), so there is nothing to march from.
    """
    masked = np.ma.MaskedArray(phi, ~passable)
    if speed is None:
        out = skfmm.distance(masked, dx=dx, order=1, narrow=narrow)
    else:
        out = skfmm.travel_time(masked, speed, dx=dx, order=1, narrow=narrow)
    return np.where(passable, np.ma.filled(out, np.inf), np.inf)


class DistanceField:
    """A geodesic distance field as FMM computed it: on the cropped (maybe coarsened) box.

    Read it at a few cells with :meth:`at_ij` (what a global decision needs: frontier cells),
    or as a full-resolution ``(H, W)`` array with :meth:`full` (cached). Both give the same
    values: bilinear interpolation of the coarse field at fine cell centres, ``inf`` on fine
    cells that are not traversable, plus the snapping hop.
    """

    def __init__(self, shape, coarse, k, box, crop, source_ij, hop_m) -> None:
        self.shape = tuple(shape)
        self.coarse = coarse  # distances on the grid FMM ran on, metres
        self.k = int(k)  # coarsening factor
        self.box = box  # (i0, i1, j0, j1) of the crop in the full grid
        self.crop = crop  # fine traversable cells of the crop
        self.source_ij = source_ij  # (snapped) source, continuous cell coordinates
        self.hop_m = float(hop_m)
        self._full: np.ndarray | None = None

    @classmethod
    def unreachable(cls, shape) -> DistanceField:
        """A field that is ``inf`` everywhere (the source could not be placed)."""
        return cls(shape, None, 1, None, None, None, 0.0)

    def full(self) -> np.ndarray:
        """``(H, W)`` float64 distances in metres (a cached array: do not modify it)."""
        if self._full is None:
            out = np.full(self.shape, np.inf)
            if self.coarse is not None:
                i0, i1, j0, j1 = self.box
                ch, cw = i1 - i0, j1 - j0
                if self.k > 1:
                    dist = _upsample(self.coarse, self.k, (ch, cw))
                    si, sj = self.source_ij
                    core = np.hypot(*np.ogrid[i0 - si : i1 - si, j0 - sj : j1 - sj])
                    dist = np.where(self.crop | (core <= CORE_RADIUS_CELLS * self.k), dist, np.inf)
                else:
                    dist = self.coarse
                out[i0:i1, j0:j1] = dist + self.hop_m
            self._full = out
        return self._full

    def at_ij(self, cells_ij: np.ndarray) -> np.ndarray:
        """Distances at integer cells ``(N, 2)``, metres; ``inf`` outside the grid/crop."""
        cells = np.asarray(cells_ij, dtype=np.int64).reshape(-1, 2)
        if self._full is not None:
            return distance_at_ij(self._full, cells)
        out = np.full(len(cells), np.inf)
        if self.coarse is None or len(cells) == 0:
            return out
        i0, i1, j0, j1 = self.box
        ci, cj = cells[:, 0] - i0, cells[:, 1] - j0
        inside = (ci >= 0) & (ci < i1 - i0) & (cj >= 0) & (cj < j1 - j0)
        ci, cj = ci[inside], cj[inside]
        if self.k == 1:
            out[inside] = self.coarse[ci, cj] + self.hop_m
            return out
        k, c = self.k, self.coarse
        a0, a1, ta = _coarse_coords(ci, k, c.shape[0])
        b0, b1, tb = _coarse_coords(cj, k, c.shape[1])
        cb = np.minimum(c, _BIG)
        v = (1 - ta) * ((1 - tb) * cb[a0, b0] + tb * cb[a0, b1]) + ta * (
            (1 - tb) * cb[a1, b0] + tb * cb[a1, b1]
        )
        v = np.where(v < _BIG / (8 * k * k), v, c[ci // k, cj // k])
        si, sj = self.source_ij
        core = np.hypot(ci + i0 - si, cj + j0 - sj) <= CORE_RADIUS_CELLS * k
        out[inside] = np.where(self.crop[ci, cj] | core, v, np.inf) + self.hop_m
        return out


def geodesic_field(
    traversable: np.ndarray,
    source_ij: tuple[float, float],
    resolution: float,
    *,
    seed_radius_cells: float = SEED_RADIUS_CELLS,
    snap_radius_cells: float = 6.0,
    max_cells: int | None = MAX_CELLS,
    margin_cells: int = 2,
) -> DistanceField:
    """Geodesic distance from a source point as a :class:`DistanceField` (the arguments are
    those of :func:`geodesic_distance`); reading it at a few cells skips the full-resolution
    upsampling."""
    trav = np.asarray(traversable, dtype=bool)
    if trav.ndim != 2:
        raise ValueError(f"traversable must be a 2D bool array, got shape {trav.shape}")
    if resolution <= 0:
        raise ValueError(f"resolution must be > 0 metres, got {resolution}")
    if seed_radius_cells < CORE_RADIUS_CELLS:
        raise ValueError(
            f"seed_radius_cells must be >= {CORE_RADIUS_CELLS}, got {seed_radius_cells}"
        )
    h, w = trav.shape
    snapped = _snap_source(trav, source_ij, snap_radius_cells)
    if snapped is None:
        return DistanceField.unreachable((h, w))
    si, sj, hop_cells = snapped

    # Crop: bounding box of the traversable cells and the seed disc, plus a margin.
    rows, cols = np.flatnonzero(trav.any(axis=1)), np.flatnonzero(trav.any(axis=0))
    r = seed_radius_cells
    i0 = max(0, min(rows[0], int(math.floor(si - r))) - margin_cells)
    i1 = min(h, max(rows[-1], int(math.ceil(si + r))) + margin_cells + 1)
    j0 = max(0, min(cols[0], int(math.floor(sj - r))) - margin_cells)
    j1 = min(w, max(cols[-1], int(math.ceil(sj + r))) + margin_cells + 1)
    crop = trav[i0:i1, j0:j1]
    ch, cw = crop.shape

    k = coarsen_factor((ch, cw), max_cells)
    if k > 1:
        hp, wp = -(-ch // k) * k, -(-cw // k) * k
        padded = np.zeros((hp, wp), dtype=bool)
        padded[:ch, :cw] = crop
        grid = padded.reshape(hp // k, k, wp // k, k).any(axis=(1, 3))
    else:
        grid = crop
    # Continuous coordinates of the source on the (coarse) grid: fine centre (i, j) lies at
    # ((i + 0.5) / k - 0.5) in coarse cells.
    gi = (si - i0 + 0.5) / k - 0.5
    gj = (sj - j0 + 0.5) / k - 0.5
    gr = max(seed_radius_cells / k, CORE_RADIUS_CELLS)
    dx = resolution * k

    ii, jj = np.ogrid[: grid.shape[0], : grid.shape[1]]
    rho = np.hypot(ii - gi, jj - gj)
    # The seed disc only sets the zero contour; of its cells, only a core of CORE_RADIUS_CELLS
    # around the source is forced passable, so the disc never reaches across a thin wall.
    passable = grid | (rho <= CORE_RADIUS_CELLS)
    try:
        dist = march(rho - gr, passable, dx) + gr * dx
    except ValueError:  # no zero contour among the unmasked cells: the seed is walled in
        dist = np.full(grid.shape, np.inf)
    # Inside the seed disc the straight-line distance is exact (and skfmm's is not).
    dist = np.where(passable, np.where(rho <= gr, rho * dx, dist), np.inf)
    return DistanceField((h, w), dist, k, (i0, i1, j0, j1), crop, (si, sj), hop_cells * resolution)


def geodesic_distance(
    traversable: np.ndarray, source_ij: tuple[float, float], resolution: float, **options
) -> np.ndarray:
    """Geodesic distance in metres from a source point to every cell, ``inf`` where unreachable.

    Args:
        traversable: ``(H, W)`` bool, cells a path may use (see :func:`traversable_map`).
        source_ij: Source in continuous cell coordinates ``(i, j)`` (cell centres are integers;
            see :func:`world_to_fractional_ij`).
        resolution: Cell size in metres.
        **options: Keyword options of :func:`geodesic_field`:

            * ``seed_radius_cells``: radius of the seed disc in cells (a bigger disc cuts
              first-order FMM's overestimate near the source: 4 cells gives < 5 % relative
              error beyond 0.25 m);
            * ``snap_radius_cells``: a source on a non-traversable cell (a robot pushed into
              the dilation band) is moved to the nearest traversable cell within this radius and
              the straight hop is added to every distance; farther, everything is ``inf``;
            * ``max_cells``: coarsen the cropped box by the smallest integer factor that brings
              it under this many cells (None: never coarsen);
            * ``margin_cells``: border kept around the bounding box of the traversable cells.

    Returns:
        ``(H, W)`` float64 distances in metres; ``inf`` on non-traversable and unreachable cells
        (the few cells next to the source excepted).
    """
    return geodesic_field(traversable, source_ij, resolution, **options).full()


def _coarse_coords(idx: np.ndarray, k: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For fine indices along one axis: the two coarse neighbours and the weight of the second
    (fine centre ``i`` lies at ``(i + 0.5) / k - 0.5`` coarse cells, clipped to the grid)."""
    f = np.clip((np.asarray(idx) + 0.5) / k - 0.5, 0, n - 1)
    lo = np.minimum(f.astype(np.int64), max(n - 2, 0))
    return lo, np.minimum(lo + 1, n - 1), f - lo


def _upsample(coarse: np.ndarray, k: int, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear interpolation of a coarse field at the fine cell centres, done separably (rows,
    then columns). Where a neighbour with non-zero weight is ``inf`` (next to a wall) the fine
    cell takes its own block's value: ``inf`` is replaced by a huge finite value first, and a
    result that big marks the contaminated cells (the smallest non-zero weight is
    ``1 / (4 k^2)``)."""
    ch, cw = shape
    i0, i1, ti = _coarse_coords(np.arange(ch), k, coarse.shape[0])
    j0, j1, tj = _coarse_coords(np.arange(cw), k, coarse.shape[1])
    c = np.minimum(coarse, _BIG)
    rows = c[:, j0] * (1.0 - tj) + c[:, j1] * tj
    bil = rows[i0] * (1.0 - ti[:, None]) + rows[i1] * ti[:, None]
    own = np.repeat(np.repeat(coarse, k, axis=0), k, axis=1)[:ch, :cw]
    return np.where(bil < _BIG / (8 * k * k), bil, own)


def coarsen_factor(shape: tuple[int, int], max_cells: int | None = MAX_CELLS) -> int:
    """The factor :func:`geodesic_distance` would coarsen a box of ``shape`` cells by."""
    ch, cw = shape
    if max_cells is None or ch * cw <= max_cells:
        return 1
    k = int(math.ceil(math.sqrt(ch * cw / max_cells)))
    while math.ceil(ch / k) * math.ceil(cw / k) > max_cells:
        k += 1
    return k


def distance_at_ij(distance: np.ndarray, points_ij: np.ndarray) -> np.ndarray:
    """Read a distance field at integer cells ``(N, 2)``; cells outside the grid read ``inf``."""
    pts = np.asarray(points_ij, dtype=np.int64).reshape(-1, 2)
    h, w = distance.shape
    inside = (pts[:, 0] >= 0) & (pts[:, 0] < h) & (pts[:, 1] >= 0) & (pts[:, 1] < w)
    out = np.full(len(pts), np.inf)
    out[inside] = distance[pts[inside, 0], pts[inside, 1]]
    return out


def nearest_cell_ij(distance: np.ndarray, cells_ij: np.ndarray) -> tuple[float, np.ndarray]:
    """The smallest distance over a set of cells ``(N, 2)`` and the cell that has it.

    Used to read a frontier cluster's distance: its nearest reachable cell, not one fixed point
    that may sit in the dilation band. Returns ``(inf, cells[0])`` when none is reachable.
    """
    cells = np.asarray(cells_ij, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 0:
        raise ValueError("cells_ij must hold at least one cell")
    d = distance_at_ij(distance, cells)
    k = int(np.argmin(d))
    return float(d[k]), cells[k]
