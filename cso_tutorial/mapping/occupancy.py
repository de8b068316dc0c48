"""Log-odds occupancy grid mapping from 2D lidar scans (Thrun, Burgard and Fox, *Probabilistic
Robotics*, 2005, chapter 9).

Each cell stores ``l = log(p / (1 - p))``, starting at 0 (p = 0.5, unknown). A scan adds
``l_free`` to every cell a beam crosses before its end and ``l_occ`` to the cell its hit lies in;
beams that hit nothing (max-range readings) mark free only. Each cell is updated at most once per
scan, an occupied update wins over a free one, and the result is clamped to ``[l_min, l_max]``
so that a cell can always change its mind.

Depth camera (:data:`~cso_tutorial.world.robots.ORBBEC_DABAI`, a 2D fan of 0.3 to 3.0 m): the
same rules, as Active Neural SLAM projects only valid depth. A beam with no return within 3.0 m
sees the floor up to 3.0 m, so it marks free space up to 3.0 m and nothing occupied (a max-range
reading, as for a lidar: leaving those cells unknown would hide every open room farther than the
camera's range behind an unending frontier at 3 m); a return closer than 0.3 m is invalid
(``scan.valid`` False: the camera reports no depth there, so the cells along the beam are neither
known free nor known occupied) and the beam marks nothing.

Ray traversal is an exact, vectorised grid traversal in the spirit of Amanatides and Woo (1987):
a beam from ``(u0, v0)`` (cell units) crosses the vertical grid lines ``u = k`` and the horizontal
lines ``v = m`` at parameters that are known in closed form, and each crossing enters exactly one
new cell. All crossings of all beams are generated at once as one flat (ragged) array with
``np.repeat``, so there is no Python loop over beams or cells, and every cell a beam passes
through is visited (a fixed-step sampler misses cells whose corner a beam only clips).

Conventions follow :class:`~cso_tutorial.world.FloorPlan`: cell ``(i, j)`` covers
``x in [ox + j*res, ox + (j+1)*res)`` and ``y in [oy + i*res, oy + (i+1)*res)``; row ``i`` grows
with ``y``.

Known, free and occupied (the course's definitions): free is ``p < 0.35``, occupied ``p > 0.65`` and
known is ``|l|`` above ``logit(0.65)``, so ``known == free | occupied`` exactly. The default
increments make one observation decisive (``l_free = logit(0.3)``, ``l_occ = logit(0.9)``).
"""

from __future__ import annotations

import math

import numpy as np

from ..world.floorplan import FREE, OCCUPIED, FloorPlan
from ..world.lidar import LidarScan

#: Probability below which a cell is free, above which (``1 - P_FREE``) it is occupied.
P_FREE = 0.35
P_OCCUPIED = 0.65


def logit(p: float) -> float:
    """Log-odds ``log(p / (1 - p))`` of a probability in ``(0, 1)``."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"probability must be in (0, 1), got {p}")
    return math.log(p / (1.0 - p))


#: Absolute log-odds above which a cell counts as known (``logit(0.65)`` = 0.619).
KNOWN_THRESHOLD = logit(P_OCCUPIED)
#: Parameter offset (cell units) that moves a grid-line crossing into the cell it enters.
_STEP_IN = 1e-7
#: Crossings closer than this (cell units) to a beam's end are not free: a hit on a wall face
#: lies exactly on a grid line, and the cell beyond it is the wall.
_END_MARGIN = 1e-6
_FLOOR_SHIFT = 1 << 20


class OccupancyGrid:
    """A log-odds occupancy grid, integrated scan by scan.

    Args:
        shape: ``(H, W)`` cells.
        resolution: Cell size, metres (default 5 cm).
        origin: World ``(x, y)`` in metres of the lower-left corner of cell ``(0, 0)``.
        l_free: Log-odds added to a cell a beam crosses (negative).
        l_occ: Log-odds added to the cell holding a beam's hit (positive).
        l_min: Lower clamp of the log-odds (``-2`` is p = 0.12).
        l_max: Upper clamp of the log-odds (``3.5`` is p = 0.97).

    Attributes:
        log_odds: ``(H, W)`` float32 log-odds; writable (tests and exercises set it directly).
    """

    def __init__(
        self,
        shape: tuple[int, int],
        resolution: float = 0.05,
        origin: tuple[float, float] = (0.0, 0.0),
        l_free: float = logit(0.3),
        l_occ: float = logit(0.9),
        l_min: float = -2.0,
        l_max: float = 3.5,
    ) -> None:
        shape = tuple(int(s) for s in shape)
        if len(shape) != 2 or min(shape) < 1:
            raise ValueError(f"OccupancyGrid shape must be (H, W) with H, W >= 1, got {shape}")
        if not (np.isfinite(resolution) and resolution > 0):
            raise ValueError(f"OccupancyGrid resolution must be > 0 metres, got {resolution}")
        if not (l_free < 0 < l_occ):
            raise ValueError(f"need l_free < 0 < l_occ, got l_free={l_free}, l_occ={l_occ}")
        if not (l_min <= -KNOWN_THRESHOLD and l_max >= KNOWN_THRESHOLD):
            raise ValueError(
                f"clamps [l_min, l_max] = [{l_min}, {l_max}] must contain "
                f"[-{KNOWN_THRESHOLD:.3f}, {KNOWN_THRESHOLD:.3f}] or no cell could become known"
            )
        self.shape: tuple[int, int] = shape  # type: ignore[assignment]
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.l_free, self.l_occ = float(l_free), float(l_occ)
        self.l_min, self.l_max = float(l_min), float(l_max)
        self.log_odds = np.zeros(shape, dtype=np.float32)
        self._scratch = _Scratch()

    # ------------------------------------------------------------------------ construction
    @classmethod
    def for_plan(cls, plan: FloorPlan, **kwargs) -> OccupancyGrid:
        """An empty grid with the shape, resolution and origin of ``plan``."""
        return cls(plan.shape, plan.resolution, plan.origin, **kwargs)

    @classmethod
    def from_states(
        cls,
        states: np.ndarray,
        resolution: float = 0.05,
        origin: tuple[float, float] = (0.0, 0.0),
        **kwargs,
    ) -> OccupancyGrid:
        """A grid from a cell-state array (``FREE`` 0, ``OCCUPIED`` 1, anything else unknown).

        Free cells get ``l_min``, occupied ``l_max``, others 0: handy for hand-made test maps.
        """
        states = np.asarray(states)
        grid = cls(states.shape, resolution, origin, **kwargs)
        grid.log_odds[states == FREE] = grid.l_min
        grid.log_odds[states == OCCUPIED] = grid.l_max
        return grid

    # ------------------------------------------------------------------------- coordinates
    # The same cell convention as FloorPlan, so the same code (it reads origin and resolution).
    world_to_cell = FloorPlan.world_to_cell
    cell_to_world = FloorPlan.cell_to_world

    def in_bounds_cell(self, i, j) -> np.ndarray:
        """True where cell indices ``(i, j)`` lie inside the grid."""
        h, w = self.shape
        i, j = np.asarray(i), np.asarray(j)
        return (i >= 0) & (i < h) & (j >= 0) & (j < w)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` in metres, for ``imshow(..., origin="lower")``."""
        ox, oy = self.origin
        h, w = self.shape
        return (ox, ox + w * self.resolution, oy, oy + h * self.resolution)

    @property
    def cell_area_m2(self) -> float:
        return self.resolution**2

    # ------------------------------------------------------------------------------- masks
    def probability(self) -> np.ndarray:
        """``(H, W)`` float32 occupancy probability ``1 / (1 + exp(-l))``."""
        return (1.0 / (1.0 + np.exp(-self.log_odds))).astype(np.float32)

    @property
    def known(self) -> np.ndarray:
        """Cells whose absolute log-odds exceeds ``KNOWN_THRESHOLD`` (``free | occupied``)."""
        return np.abs(self.log_odds) > KNOWN_THRESHOLD

    @property
    def free(self) -> np.ndarray:
        """Known free cells, ``p < 0.35``."""
        return self.log_odds < -KNOWN_THRESHOLD

    @property
    def occupied(self) -> np.ndarray:
        """Known occupied cells, ``p > 0.65``."""
        return self.log_odds > KNOWN_THRESHOLD

    @property
    def unknown(self) -> np.ndarray:
        """Cells that are neither free nor occupied."""
        return ~self.known

    def known_bbox(self, margin: int = 0) -> tuple[slice, slice]:
        """Row and column slices of the smallest box holding every known cell, grown by
        ``margin`` cells and clipped to the grid; an empty box ``(0:0, 0:0)`` if none is known."""
        known = self.known
        rows = np.flatnonzero(known.any(axis=1))
        if rows.size == 0:
            return slice(0, 0), slice(0, 0)
        cols = np.flatnonzero(known.any(axis=0))
        h, w = self.shape
        return (
            slice(max(int(rows[0]) - margin, 0), min(int(rows[-1]) + 1 + margin, h)),
            slice(max(int(cols[0]) - margin, 0), min(int(cols[-1]) + 1 + margin, w)),
        )

    # ------------------------------------------------------------------------------ areas
    def explored_area_m2(self) -> float:
        """Known cells times the cell area, m^2."""
        return float(np.count_nonzero(self.known)) * self.cell_area_m2

    def coverage(self, plan: FloorPlan) -> float:
        """Explored and explorable over explorable (``plan.reachable``), in ``[0, 1]``.

        Raises:
            ValueError: ``plan`` does not have this grid's shape.
        """
        if tuple(plan.shape) != self.shape:
            raise ValueError(
                f"coverage: plan {plan.name!r} has shape {plan.shape}, grid has {self.shape}; "
                "build the grid with OccupancyGrid.for_plan(plan)"
            )
        explorable = plan.reachable
        return float(np.count_nonzero(explorable & self.known)) / float(
            np.count_nonzero(explorable)
        )

    # ------------------------------------------------------------------------- integration
    def _check_inside(self, x: float, y: float, what: str) -> None:
        finite = bool(np.isfinite(x) and np.isfinite(y))
        if not (finite and self.in_bounds_cell(*self.world_to_cell(x, y))):
            xmin, xmax, ymin, ymax = self.extent
            raise ValueError(
                f"{what} ({x:.3f}, {y:.3f}) m lies outside the grid, which covers "
                f"x in [{xmin:.3f}, {xmax:.3f}) and y in [{ymin:.3f}, {ymax:.3f}) m"
            )

    def beam_cells(self, scan: LidarScan) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell indices a scan marks free and occupied (before any update).

        Free: the lidar's own cell and every cell a beam enters before its end point (or before it
        leaves the grid). Occupied: the cell just beyond each hit beam's end point (a hit on a wall
        face lies on a grid line; the cell beyond it is the wall). Beams flagged invalid
        (``scan.valid`` False) add nothing. Cells outside the grid are dropped; a cell crossed by
        several beams appears several times.

        Returns:
            ``(free_flat, occupied_flat)`` int64 indices into ``log_odds.ravel()``.
        """
        free, occ = self._beam_cells(scan)
        return free.copy(), occ

    def _beam_cells(self, scan: LidarScan) -> tuple[np.ndarray, np.ndarray]:
        # The free indices are a view into the scratch space, valid until the next call.
        res = self.resolution
        h, w = self.shape
        u0 = (scan.origin[0] - self.origin[0]) / res  # lidar position in cell units
        v0 = (scan.origin[1] - self.origin[1]) / res
        angles, ranges, hit = scan.angles, scan.ranges, scan.hit
        if (
            scan.valid is not None
        ):  # invalid beams (a depth camera's too-close returns) mark nothing
            keep = np.asarray(scan.valid, dtype=bool)
            angles, ranges = np.asarray(angles)[keep], np.asarray(ranges)[keep]
            hit = np.asarray(hit)[keep]
        a = scan.heading + np.asarray(angles, dtype=float)
        c, s = np.cos(a), np.sin(a)
        length = np.asarray(ranges, dtype=float) / res
        fu0, fv0 = math.floor(u0), math.floor(v0)
        # Free space ends at the beam end or where the beam leaves the grid, whichever is first.
        with np.errstate(divide="ignore"):
            exit_u = np.where(c > 0, (w - u0) / c, np.where(c < 0, -u0 / c, np.inf))
            exit_v = np.where(s > 0, (h - v0) / s, np.where(s < 0, -v0 / s, np.inf))
        reach = np.minimum(length, np.minimum(exit_u, exit_v)) - _END_MARGIN
        n_u, g_u = _crossing_counts(u0, fu0, c, reach)
        n_v, g_v = _crossing_counts(v0, fv0, s, reach)
        tu, tv = int(n_u.sum()), int(n_v.sum())
        free = self._scratch.get("free", tu + tv + 1, np.int64)
        self._fill_crossings(free[:tu], n_u, g_u, fu0, v0, c, s, 1, w)  # lines u = k
        self._fill_crossings(free[tu:-1], n_v, g_v, fv0, u0, s, c, w, 1)  # lines v = k
        free[-1] = fv0 * w + fu0

        hit = np.asarray(hit, dtype=bool)
        end = length[hit] + _STEP_IN
        hi = _floor_int(v0 + end * s[hit])
        hj = _floor_int(u0 + end * c[hit])
        ok = (hi >= 0) & (hi < h) & (hj >= 0) & (hj < w)
        return free, hi[ok] * w + hj[ok]

    def _fill_crossings(
        self,
        out: np.ndarray,
        n: np.ndarray,
        g: np.ndarray,
        fp0: int,
        q0: float,
        dp: np.ndarray,
        dq: np.ndarray,
        stride_p: int,
        stride_q: int,
    ) -> None:
        """Write the flat indices of the cells beams enter across the grid lines ``p = k``.

        Beam ``b`` starts at ``p0`` along the line-normal axis (cell units; ``fp0 = floor(p0)``)
        and ``q0`` along the other, direction ``(dp[b], dq[b])``. Its ``m``-th crossing
        (``m < n[b]``) is at ``t = (g[b] + m) / |dp|`` (line ``fp0 + 1 + m`` going up,
        ``fp0 - m`` going down) and enters the cell ``p = fp0 + sign(dp) (1 + m)``,
        ``q = floor(q0 + t dq)``. All crossings of all beams are one ragged array; every buffer
        comes from the scratch space (fresh large arrays cost as much in page faults as the
        arithmetic itself).
        """
        total = out.size
        if total == 0:
            return
        sc = self._scratch
        nz = np.flatnonzero(n)
        nn = n[nz]
        m = sc.get("m", total, np.float64)  # crossing number along its beam
        np.subtract(sc.arange(total), np.repeat((np.cumsum(nn) - nn).astype(np.float64), nn), out=m)
        adp = np.abs(dp[nz])
        slope = dq[nz] / adp
        sign = np.where(dp[nz] > 0, 1.0, -1.0)
        q_first = q0 + (g[nz] + _STEP_IN * adp) * slope + _FLOOR_SHIFT  # nudged into the cell
        val = sc.get("val", total, np.float64)
        np.multiply(np.repeat(slope, nn), m, out=val)
        val += np.repeat(q_first, nn)
        np.copyto(out, val, casting="unsafe")  # truncation of a positive value: floor
        out *= stride_q
        np.multiply(np.repeat(sign * stride_p, nn), m, out=val)
        val += np.repeat((fp0 + sign) * stride_p - _FLOOR_SHIFT * stride_q, nn)
        np.add(out, val, out=out, casting="unsafe")

    def integrate(self, scan: LidarScan, pose: tuple[float, float, float] | None = None) -> None:
        """Fuse one scan into the grid.

        Args:
            scan: The scan; beams start at ``scan.origin`` along ``scan.heading + scan.angles``
                (the origin already includes the sensor's mount offset). A beam with
                ``hit=False`` marks free up to its range and nothing occupied; a beam with
                ``scan.valid`` False marks nothing (see the module docstring).
            pose: The robot pose ``(x, y, theta)`` (metres, radians) the scan was taken from; it
                is only checked to lie inside the grid.

        Raises:
            ValueError: the pose or the lidar origin lies outside the grid.
        """
        if pose is not None:
            self._check_inside(float(pose[0]), float(pose[1]), "pose")
        self._check_inside(float(scan.origin[0]), float(scan.origin[1]), "lidar origin")
        free, occ = self._beam_cells(scan)
        flat = self.log_odds.reshape(-1)
        # Fancy assignment with repeated indices writes the same value each time, so every cell
        # is updated once per scan however many beams cross it; hits are computed from the old
        # values and written last, so they override a free update of the same cell.
        occ_value = flat[occ]
        occ_value += np.float32(self.l_occ)
        np.minimum(occ_value, np.float32(self.l_max), out=occ_value)
        free_value = self._scratch.get("free_value", free.size, np.float32)
        np.take(flat, free, out=free_value)
        free_value += np.float32(self.l_free)
        np.maximum(free_value, np.float32(self.l_min), out=free_value)
        flat[free] = free_value
        flat[occ] = occ_value

    def reset(self) -> None:
        """Forget everything (all cells back to log-odds 0)."""
        self.log_odds.fill(0.0)

    def copy(self) -> OccupancyGrid:
        """An independent copy."""
        other = OccupancyGrid(
            self.shape,
            self.resolution,
            self.origin,
            self.l_free,
            self.l_occ,
            self.l_min,
            self.l_max,
        )
        other.log_odds[...] = self.log_odds
        return other

    def __repr__(self) -> str:
        h, w = self.shape
        return (
            f"OccupancyGrid(cells={h}x{w}, resolution={self.resolution} m, "
            f"known={np.count_nonzero(self.known)} cells)"
        )


def _floor_int(x: np.ndarray) -> np.ndarray:
    """``floor(x)`` as int64 for ``x > -2**20``; a shifted cast is several times faster than
    ``np.floor(x).astype(int)``."""
    return (x + _FLOOR_SHIFT).astype(np.int64) - _FLOOR_SHIFT


def _crossing_counts(
    p0: float, fp0: int, d: np.ndarray, reach: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per beam: how many grid lines ``p = k`` it crosses before ``reach`` (cell units), and
    ``g``, the distance along ``p`` from ``p0`` to the first such line."""
    g = np.where(d > 0, fp0 + 1 - p0, p0 - fp0)
    n = np.maximum(np.ceil(reach * np.abs(d) - g), 0).astype(np.int64)
    n[d == 0] = 0
    return n, g


class _Scratch:
    """Reusable work buffers, grown on demand."""

    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}
        self._arange = np.zeros(0)

    def get(self, name: str, size: int, dtype) -> np.ndarray:
        buf = self._buffers.get(name)
        if buf is None or buf.size < size:
            buf = np.empty(max(int(size * 1.25), 1024), dtype=dtype)
            self._buffers[name] = buf
        return buf[:size]

    def arange(self, size: int) -> np.ndarray:
        """``0, 1, ..., size - 1`` as float64 (a view of a cached array)."""
        if self._arange.size < size:
            self._arange = np.arange(max(int(size * 1.25), 1024), dtype=np.float64)
        return self._arange[:size]
