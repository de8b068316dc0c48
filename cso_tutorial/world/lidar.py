"""Exact, vectorised 2D lidar against axis-aligned boxes and circles.

Why not pymunk queries: one ``segment_query_first`` costs about 3 microseconds from Python, so a
61-beam scan is a Python loop of ~200 microseconds. The wall geometry of a :class:`FloorPlan` is a
set of rectangles, so every beam can be intersected with every nearby rectangle at once with the
slab method (Kay and Kajiya, 1986) in a handful of numpy operations over a ``(beams, boxes)``
array; boxes out of range are culled first. The result is exact to float rounding (tested to
1e-6 m against analytic distances) and several times faster than the query loop
(``benchmarks/bench_world.py`` prints the ratio).

The same caster senses the LIMO's depth camera as a 2D fan (:data:`~.robots.ORBBEC_DABAI`): a
:class:`Lidar` of a forward-facing spec with a narrow field of view, mounted at the robot's
``camera_offset``; its returns closer than ``range_min`` are flagged invalid
(:attr:`LidarScan.valid`) rather than clipped.

Edge convention: a beam that runs exactly along a box edge is treated as infinitesimally rotated
counter-clockwise (zero direction components are replaced by +1e-15), so rays never slip through
the seam between two touching boxes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .robots import LidarSpec

#: Stands in for an exact zero direction cosine, so that a beam parallel to an axis divides safely.
TINY = 1e-15
#: Above this many (beam, box) pairs an evenly spaced scan uses the angular culling of
#: :meth:`RayCaster._cast_boxes_sparse`; below it one dense array is faster.
DENSE_LIMIT = 50_000


@dataclass(frozen=True)
class LidarScan:
    """One scan.

    Attributes:
        angles: Beam angles in the robot frame, radians (``(B,)``).
        ranges: Distances from the lidar in metres, in ``[range_min, range_max]``; a beam that hits
            nothing reads ``range_max``; one closer than ``range_min`` reads ``range_min``.
        hit: True where the beam hit an obstacle within ``range_max``.
        origin: Lidar position ``(x, y)`` in the world, metres.
        heading: Robot heading, radians (beam ``k`` points along ``heading + angles[k]``).
        valid: ``(B,)`` bool, False where the reading carries no information (a depth camera's
            return closer than its ``range_min``: :attr:`LidarSpec.invalid_below_min`), or None
            when every beam is valid (the lidars). The map ignores invalid beams.
    """

    angles: np.ndarray
    ranges: np.ndarray
    hit: np.ndarray
    origin: tuple[float, float]
    heading: float
    valid: np.ndarray | None = None

    def endpoints(self) -> np.ndarray:
        """World coordinates ``(B, 2)`` of the beam ends."""
        a = self.heading + self.angles
        return np.stack(
            [self.origin[0] + self.ranges * np.cos(a), self.origin[1] + self.ranges * np.sin(a)],
            axis=1,
        )


def _slab(tx1, tx2, ty1, ty2) -> np.ndarray:
    """Entry distance of the slab test (``inf`` on a miss, 0 when the ray starts inside)."""
    t_near = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
    t_far = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
    return np.where((t_near <= t_far) & (t_far >= 0.0), np.maximum(t_near, 0.0), np.inf)


def _uniform_step(directions: np.ndarray) -> float | None:
    """The spacing of evenly spaced, increasing directions, or None."""
    if directions.ndim != 1 or directions.size < 3:
        return None
    d = np.diff(directions)
    step = float(d[0])
    return step if step > 0 and np.abs(d - step).max() < 1e-9 else None


def beam_pairs(
    rel: np.ndarray, lo: np.ndarray, hi: np.ndarray, step: float, beams: int
) -> tuple[np.ndarray, np.ndarray]:
    """The (box, beam) pairs whose beam lies within a box's angular interval, plus one beam on
    each side for rounding.

    Args:
        rel: ``(M,)`` angle of each box centre past the first beam, radians in ``[0, 2 pi)``.
        lo, hi: ``(M,)`` the box's angular interval around its centre (``lo <= 0 <= hi``).
        step: Spacing of the evenly spaced beams, radians.
        beams: Number of beams.

    Returns:
        ``(box, beam)`` index arrays of equal length.
    """
    boxes, k_lo, k_hi = [], [], []
    for shift in (0.0, -2 * np.pi, 2 * np.pi):  # the interval may wrap past either end
        klo = np.maximum(np.ceil((rel + shift + lo) / step).astype(np.int64) - 1, 0)
        khi = np.minimum(np.floor((rel + shift + hi) / step).astype(np.int64) + 1, beams - 1)
        keep = khi >= klo
        boxes.append(np.flatnonzero(keep))
        k_lo.append(klo[keep])
        k_hi.append(khi[keep])
    box, klo, khi = np.concatenate(boxes), np.concatenate(k_lo), np.concatenate(k_hi)
    width = khi - klo + 1
    start = np.cumsum(width) - width
    return np.repeat(box, width), np.repeat(klo - start, width) + np.arange(int(width.sum()))


class RayCaster:
    """Casts many rays at once against static boxes ``(xmin, ymin, xmax, ymax)`` and circles."""

    def __init__(self, boxes: np.ndarray, circles: np.ndarray | None = None) -> None:
        boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
        self.boxes = boxes
        self._xmin, self._ymin, self._xmax, self._ymax = (boxes[:, k].copy() for k in range(4))
        self.circles = (
            np.zeros((0, 3)) if circles is None else np.asarray(circles, float).reshape(-1, 3)
        )

    def _nearby(self, x: float, y: float, max_range: float) -> np.ndarray:
        dx = np.maximum(np.maximum(self._xmin - x, x - self._xmax), 0.0)
        dy = np.maximum(np.maximum(self._ymin - y, y - self._ymax), 0.0)
        return np.flatnonzero(dx * dx + dy * dy <= max_range * max_range)

    def _cast_boxes_sparse(self, x, y, directions, step, inv_x, inv_y, idx) -> np.ndarray:
        """Slab test only for the (beam, box) pairs whose box spans the beam's angle.

        A box not containing the ray origin subtends an angle under pi; the beams inside it
        (plus one on each side, for rounding) are found from its corner angles, so a scan of
        B beams over M boxes costs about the number of pairs that can hit, not B x M.
        """
        b = directions.size
        x0, y0, x1, y1 = self._xmin[idx], self._ymin[idx], self._xmax[idx], self._ymax[idx]
        cen = np.arctan2(0.5 * (y0 + y1) - y, 0.5 * (x0 + x1) - x)
        corners = np.arctan2(np.stack([y0, y0, y1, y1], 1) - y, np.stack([x0, x1, x0, x1], 1) - x)
        dev = (corners - cen[:, None] + np.pi) % (2 * np.pi) - np.pi
        lo, hi = dev.min(axis=1), dev.max(axis=1)
        inside = (x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1)
        lo[inside], hi[inside] = -np.pi, np.pi
        rel = (cen - directions[0]) % (2 * np.pi)
        pair_box, beam = beam_pairs(rel, lo, hi, step, b)
        ix, iy = inv_x[beam], inv_y[beam]
        t = _slab(
            (x0[pair_box] - x) * ix,
            (x1[pair_box] - x) * ix,
            (y0[pair_box] - y) * iy,
            (y1[pair_box] - y) * iy,
        )
        out = np.full(b, np.inf)
        np.minimum.at(out, beam, t)
        return out

    def cast(self, x: float, y: float, directions: np.ndarray, max_range: float) -> np.ndarray:
        """Distance along each world direction (radians) to the first obstacle; ``inf`` if none.

        A ray that starts inside an obstacle returns 0.
        """
        c, s = np.cos(directions), np.sin(directions)
        c = np.where(c == 0.0, TINY, c)
        s = np.where(s == 0.0, TINY, s)
        inv_x, inv_y = (1.0 / c)[:, None], (1.0 / s)[:, None]
        out = np.full(directions.shape, np.inf)
        idx = self._nearby(x, y, max_range)
        if idx.size:
            step = _uniform_step(directions)
            if step is not None and directions.size * idx.size > DENSE_LIMIT:
                out = self._cast_boxes_sparse(x, y, directions, step, inv_x[:, 0], inv_y[:, 0], idx)
            else:
                tx1 = (self._xmin[idx] - x) * inv_x
                tx2 = (self._xmax[idx] - x) * inv_x
                ty1 = (self._ymin[idx] - y) * inv_y
                ty2 = (self._ymax[idx] - y) * inv_y
                out = _slab(tx1, tx2, ty1, ty2).min(axis=1)
        if len(self.circles):
            ox = x - self.circles[:, 0]
            oy = y - self.circles[:, 1]
            b = c[:, None] * ox + s[:, None] * oy
            cc = ox * ox + oy * oy - self.circles[:, 2] ** 2
            disc = b * b - cc
            root = np.sqrt(np.maximum(disc, 0.0))
            t = -b - root
            t = np.where(cc < 0.0, 0.0, t)  # starts inside
            t = np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)
            out = np.minimum(out, t.min(axis=1))
        return out


class Lidar:
    """A range sensor of a given :class:`LidarSpec`, ``offset`` metres ahead of the robot centre,
    looking along the heading (a lidar, or a depth camera as a 2D fan)."""

    def __init__(self, spec: LidarSpec, offset: float = 0.0) -> None:
        self.spec = spec
        self.offset = float(offset)
        self.angles = spec.angles()

    def scan(
        self,
        caster: RayCaster,
        pose: tuple[float, float, float],
        rng: np.random.Generator | None = None,
    ) -> LidarScan:
        """Scan from a robot pose ``(x, y, theta)``; ``rng`` adds the spec's noise when given.

        The robot's own body is not part of ``caster``'s geometry, so it never occludes a beam.
        With ``spec.invalid_below_min`` a return closer than ``range_min`` (after noise) reads
        ``range_min`` and is flagged ``valid=False``; otherwise ``valid`` is None.
        """
        x, y, th = pose
        lx, ly = x + self.offset * np.cos(th), y + self.offset * np.sin(th)
        spec = self.spec
        dist = caster.cast(lx, ly, th + self.angles, spec.range_max)
        hit = dist <= spec.range_max
        if rng is not None and (spec.noise_sigma_near > 0 or spec.noise_fraction_far > 0):
            sigma = spec.noise_sigma(np.where(hit, dist, 0.0))
            dist = np.where(hit, dist + rng.normal(size=dist.shape) * sigma, dist)
        ranges = np.clip(dist, spec.range_min, spec.range_max)
        valid = (dist >= spec.range_min) if spec.invalid_below_min else None
        return LidarScan(self.angles, ranges, hit, (float(lx), float(ly)), float(th), valid)
