"""Cell entropy and the frontier-based entropy I(M_t) of an occupancy grid.

The entropy of a cell with occupancy probability ``p`` is the binary entropy
``H(p) = -p log2 p - (1 - p) log2 (1 - p)`` bits: 1 bit for an unknown cell (p = 0.5), 0 for a
certain one. The frontier-based entropy at a point ``f`` is the map's entropy within a radius
``r_info`` of it, times the cell area::

    I_f = sum_{c : |c - f| <= r_info} H(c) * res^2      [bit m^2]

so a point whose whole disc is unknown has ``I = pi r_info^2``.

Decided cells count 0 bits (:func:`map_cell_entropy`): a known cell is free or occupied, so
its entropy is taken as that of p in {0, 1}. With clamped log-odds the raw ``H(p)`` of an
observed cell never reaches 0 (0.53 bits at the free clamp p = 0.12), which would make a fully
explored map look uncertain and bury the unknown region's signal. Cells that are observed but
undecided (0.35 <= p <= 0.65) keep their ``H(p)`` (0.93 to 1 bit).

Cells outside the grid count 0 bits (nothing there can be explored). ``I`` at chosen points uses
exact disc sums (:mod:`cso_tutorial.mapping.disc`) on the touched region only; the map at every
cell (:func:`entropy_map`) is an FFT convolution, optionally on a pooled grid.

:func:`frontier_entropy_visible` is the visibility-limited variant the definition asks for
"ideally": it counts only the cells a sensor at ``f`` could see, by casting rays on a grid
pooled by 4 (20 cm blocks; a block holding an occupied cell blocks the view). The disc version
over-counts unknown space behind a wall next to a frontier; the visible one does not, at about
the same cost for a few tens of points.
"""

from __future__ import annotations

import numpy as np
from scipy import signal, special

from .disc import block_reduce, disc_cell_counts, disc_mask, disc_sums
from .occupancy import KNOWN_THRESHOLD, OccupancyGrid

#: Default radius of the frontier-based entropy, metres.
R_INFO_M = 2.0


def cell_entropy(p) -> np.ndarray:
    """Binary entropy ``H(p)`` in bits (0 at p = 0 and p = 1, 1 at p = 0.5).

    Raises:
        ValueError: a probability lies outside ``[0, 1]``.
    """
    p = np.asarray(p, dtype=np.float64)
    if p.size and not ((p >= 0) & (p <= 1)).all():
        raise ValueError("cell_entropy: probabilities must lie in [0, 1]")
    return (special.entr(p) + special.entr(1.0 - p)) / np.log(2.0)


def map_cell_entropy(grid: OccupancyGrid) -> np.ndarray:
    """``(H, W)`` float64 cell entropy in bits: ``H(p)`` where undecided, 0 where known."""
    return _bits(grid.log_odds)


def _bits(log_odds: np.ndarray) -> np.ndarray:
    """Cell entropy (bits) of log-odds: 0 if known, 1 if never observed, ``H(p)`` otherwise.

    Only the few observed-but-undecided cells need ``H(p)``; the rest is a comparison.
    """
    known = np.abs(log_odds) > KNOWN_THRESHOLD
    bits = (~known).astype(np.float64)
    odd = ~known & (log_odds != 0)
    if odd.any():
        lo = log_odds[odd].astype(np.float64)
        bits[odd] = cell_entropy(1.0 / (1.0 + np.exp(-lo)))
    return bits


def _touched_bbox(grid: OccupancyGrid) -> tuple[slice, slice]:
    """Box holding every cell with non-zero log-odds; outside it every cell has 1 bit."""
    touched = grid.log_odds != 0
    rows = np.flatnonzero(touched.any(axis=1))
    if rows.size == 0:
        return slice(0, 0), slice(0, 0)
    cols = np.flatnonzero(touched.any(axis=0))
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


def frontier_entropy(
    grid: OccupancyGrid, points_ij: np.ndarray, r_info_m: float = R_INFO_M
) -> np.ndarray:
    """Frontier-based entropy ``I`` at each point, bit m^2.

    Args:
        grid: The occupancy grid.
        points_ij: ``(N, 2)`` integer cell indices (e.g. :func:`~.frontiers.cluster_points`).
        r_info_m: Radius of the disc summed, metres.

    Returns:
        ``(N,)`` float64.
    """
    _check_radius(r_info_m)
    pts = np.asarray(points_ij, dtype=np.int64).reshape(-1, 2)
    if pts.shape[0] == 0:
        return np.zeros(0)
    radius = r_info_m / grid.resolution
    # Sum of H = (cells of the disc inside the grid) * 1 bit + sum of (H - 1) over the touched
    # box, because H - 1 is exactly 0 on untouched cells (log-odds 0, p = 0.5).
    bits = disc_cell_counts(grid.shape, pts, radius).astype(np.float64)
    rs, cs = _touched_bbox(grid)
    if rs.stop > rs.start:
        h_minus_1 = _bits(grid.log_odds[rs, cs]) - 1.0  # 0 on untouched cells
        bits += disc_sums(h_minus_1, pts - (rs.start, cs.start), radius)
    return bits * grid.cell_area_m2


def entropy_map(grid: OccupancyGrid, r_info_m: float = R_INFO_M, pool: int = 1) -> np.ndarray:
    """Frontier-based entropy ``I`` at every cell, bit m^2, ``(H, W)`` float64.

    Args:
        grid: The occupancy grid.
        r_info_m: Radius of the disc summed, metres.
        pool: 1 gives the exact disc sum (equal to :func:`frontier_entropy` up to FFT rounding);
            ``k > 1`` sums ``k x k`` blocks first and convolves on the pooled grid with a disc of
            ``r_info / (k res)`` pooled cells (about ``k^2`` times cheaper; nearest upsampling).
    """
    _check_radius(r_info_m)
    if int(pool) < 1:
        raise ValueError(f"pool must be an integer >= 1, got {pool}")
    k = int(pool)
    h_bits = map_cell_entropy(grid)
    hh, ww = h_bits.shape
    if k > 1:
        ph, pw = -(-hh // k), -(-ww // k)
        padded = np.zeros((ph * k, pw * k))
        padded[:hh, :ww] = h_bits
        h_bits = block_reduce(padded, k)
    kernel = disc_mask(r_info_m / (grid.resolution * k)).astype(np.float64)
    info = signal.fftconvolve(h_bits, kernel, mode="same")
    np.maximum(info, 0.0, out=info)  # FFT rounding leaves tiny negatives
    if k > 1:
        info = np.repeat(np.repeat(info, k, axis=0), k, axis=1)[:hh, :ww]
    return info * grid.cell_area_m2


def frontier_entropy_visible(
    grid: OccupancyGrid,
    points_ij: np.ndarray,
    r_info_m: float = R_INFO_M,
    pool: int = 4,
) -> np.ndarray:
    """Frontier-based entropy counting only cells visible from each point, bit m^2.

    The entropy is summed in ``pool x pool`` blocks; from the block holding each point, rays at
    about one block of spacing along the rim are stepped every half block up to ``r_info_m``;
    a ray stops after the first block that holds an occupied cell (that block is seen), and the
    blocks any ray reaches within the disc are summed once. Blocks outside the grid count 0.

    Args:
        grid: The occupancy grid.
        points_ij: ``(N, 2)`` integer cell indices.
        r_info_m: Radius, metres.
        pool: Block side, cells (1 is full resolution: exact but slower).

    Returns:
        ``(N,)`` float64, at most ``frontier_entropy`` up to the pooling.
    """
    _check_radius(r_info_m)
    if int(pool) < 1:
        raise ValueError(f"pool must be an integer >= 1, got {pool}")
    k = int(pool)
    pts = np.asarray(points_ij, dtype=np.int64).reshape(-1, 2)
    if pts.shape[0] == 0:
        return np.zeros(0)
    hh, ww = grid.shape
    ph, pw = -(-hh // k), -(-ww // k)
    # Bits per block: untouched cells hold 1 bit, so only the touched box (block-aligned) needs
    # the cell entropies; elsewhere a block holds as many bits as it has cells inside the grid.
    rows_in = np.minimum(hh - np.arange(ph) * k, k)
    cols_in = np.minimum(ww - np.arange(pw) * k, k)
    blocks = np.outer(rows_in, cols_in).astype(np.float64)
    wall = np.zeros((ph, pw), dtype=bool)
    rs, cs = _touched_bbox(grid)
    if rs.stop > rs.start:
        b0, b1 = rs.start // k, -(-rs.stop // k)
        c0, c1 = cs.start // k, -(-cs.stop // k)
        sub = np.zeros(((b1 - b0) * k, (c1 - c0) * k), dtype=np.float32)  # outside the grid: 0
        src = grid.log_odds[b0 * k : b1 * k, c0 * k : c1 * k]
        sub[: src.shape[0], : src.shape[1]] = src
        bits = _bits(sub)
        bits[src.shape[0] :, :] = 0.0
        bits[:, src.shape[1] :] = 0.0
        blocks[b0:b1, c0:c1] = block_reduce(bits, k)
        wall[b0:b1, c0:c1] = block_reduce(sub > KNOWN_THRESHOLD, k, np.logical_or)

    radius = r_info_m / (grid.resolution * k)  # blocks
    n_rays = max(8, int(np.ceil(2 * np.pi * radius)))
    steps = np.arange(0.5, radius + 1e-9, 0.5)
    ang = np.linspace(-np.pi, np.pi, n_rays, endpoint=False)
    offsets = np.stack([np.outer(np.sin(ang), steps), np.outer(np.cos(ang), steps)])  # (2,R,S)
    centre = (pts // k).astype(np.float64) + 0.5  # block coordinates of each point's centre
    bi = np.floor(centre[:, 0, None, None] + offsets[0]).astype(np.int64)  # (N, R, S)
    bj = np.floor(centre[:, 1, None, None] + offsets[1]).astype(np.int64)
    inside = (bi >= 0) & (bi < ph) & (bj >= 0) & (bj < pw)
    bic, bjc = np.clip(bi, 0, ph - 1), np.clip(bj, 0, pw - 1)
    blocked = wall[bic, bjc] | ~inside
    # Seen: every sample up to and including the first blocking one along the ray.
    before = np.logical_or.accumulate(blocked, axis=2)
    seen = inside & ~np.concatenate([np.zeros_like(before[..., :1]), before[..., :-1]], axis=2)
    r = int(np.ceil(radius))
    side = 2 * r + 1
    pi_, pj_ = (pts // k)[:, 0], (pts // k)[:, 1]
    local = (bi - pi_[:, None, None] + r) * side + (bj - pj_[:, None, None] + r)
    visible = np.zeros((pts.shape[0], side * side), dtype=bool)
    rows = np.broadcast_to(np.arange(pts.shape[0])[:, None, None], local.shape)
    visible[rows[seen], local[seen]] = True
    visible[:, r * side + r] = True  # the point's own block
    di, dj = np.divmod(np.arange(side * side), side)
    in_disc = (di - r) ** 2 + (dj - r) ** 2 <= radius**2 + 1e-9
    wi = pi_[:, None] + di[None, :] - r
    wj = pj_[:, None] + dj[None, :] - r
    ok = visible & in_disc[None, :] & (wi >= 0) & (wi < ph) & (wj >= 0) & (wj < pw)
    values = blocks[np.clip(wi, 0, ph - 1), np.clip(wj, 0, pw - 1)]
    return np.where(ok, values, 0.0).sum(axis=1) * grid.cell_area_m2


def _check_radius(r_info_m: float) -> None:
    if not (np.isfinite(r_info_m) and r_info_m > 0):
        raise ValueError(f"r_info_m must be > 0 metres, got {r_info_m}")
