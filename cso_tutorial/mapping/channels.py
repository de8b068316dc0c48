"""The critic's six input channels (the CSO paper's critic input, in NeuralCoMapping's layout).

Channels, in order: obstacle (known occupied), frontiers, robot position (a disc of the robot's
radius), trajectory (the cells the robot's path crossed), explored (known cells), explorable
(the mask the caller passes, e.g. the ground truth's reachable free cells: the critic is used in
training only, so it may see privileged information). All are 0/1 float32 on a fixed square
canvas (480 x 480 by default): a smaller map sits at the canvas' lower-left corner (row 0,
column 0, the map's origin) and the rest is 0; a bigger one is first max-pooled by the smallest
integer factor that makes it fit. :func:`max_pool` then shrinks the canvas by 4 (480 -> 120).
"""

from __future__ import annotations

import math

import numpy as np

from .disc import block_reduce, disc_mask
from .occupancy import OccupancyGrid

#: Canvas side of the full-resolution channels, cells.
CANVAS = 480
#: Channel names, in order.
CHANNELS = ("obstacle", "frontiers", "robot position", "trajectory", "explored", "explorable")
#: Default radius of the robot-position disc, metres (about the LIMO's circumscribed radius).
ROBOT_RADIUS_M = 0.2


def max_pool(x: np.ndarray, k: int = 4) -> np.ndarray:
    """Max over non-overlapping ``k x k`` blocks of the last two axes.

    Sides that are not multiples of ``k`` are zero-padded first (the inputs are non-negative
    masks), so ``(C, H, W)`` becomes ``(C, ceil(H / k), ceil(W / k))``.
    """
    x = np.asarray(x)
    if int(k) < 1:
        raise ValueError(f"max_pool: k must be an integer >= 1, got {k}")
    k = int(k)
    if k == 1:
        return x.copy()
    *lead, h, w = x.shape
    ph, pw = -(-h // k), -(-w // k)
    if (ph * k, pw * k) != (h, w):
        padded = np.zeros((*lead, ph * k, pw * k), dtype=x.dtype)
        padded[..., :h, :w] = x
        x = padded
    return block_reduce(x, k, np.maximum)


def canvas_factor(shape: tuple[int, int], canvas: int = CANVAS) -> int:
    """Smallest integer pooling factor that fits a map of ``shape`` into the canvas."""
    return max(1, math.ceil(max(shape) / canvas))


def trajectory_mask(grid: OccupancyGrid, trajectory_xy: np.ndarray) -> np.ndarray:
    """Boolean ``(H, W)`` mask of the cells a polyline of world points ``(T, 2)`` passes.

    Each segment is sampled every half cell (vectorised over all segments); points outside the
    grid are dropped.
    """
    mask = np.zeros(grid.shape, dtype=bool)
    pts = np.asarray(trajectory_xy, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return mask
    if pts.shape[0] > 1:
        seg = np.diff(pts, axis=0)
        n = np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / (0.5 * grid.resolution)).astype(np.int64)
        n = np.maximum(n, 1)
        which = np.repeat(np.arange(seg.shape[0]), n)
        frac = (np.arange(which.size) - np.repeat(np.cumsum(n) - n, n)) / n[which]
        samples = np.concatenate([pts[which] + frac[:, None] * seg[which], pts[-1:]])
    else:
        samples = pts
    i, j = grid.world_to_cell(samples[:, 0], samples[:, 1])
    ok = grid.in_bounds_cell(i, j)
    mask[i[ok], j[ok]] = True
    return mask


def robot_mask(grid: OccupancyGrid, pose, radius_m: float = ROBOT_RADIUS_M) -> np.ndarray:
    """Boolean ``(H, W)`` mask of the cells within ``radius_m`` of the robot's centre."""
    mask = np.zeros(grid.shape, dtype=bool)
    ci, cj = (int(v) for v in grid.world_to_cell(float(pose[0]), float(pose[1])))
    disc = disc_mask(radius_m / grid.resolution)
    r = disc.shape[0] // 2
    di, dj = np.nonzero(disc)
    i, j = ci + di - r, cj + dj - r
    ok = grid.in_bounds_cell(i, j)
    mask[i[ok], j[ok]] = True
    return mask


def critic_channels(
    grid: OccupancyGrid,
    explorable: np.ndarray,
    pose,
    trajectory_xy: np.ndarray,
    frontier: np.ndarray,
    robot_radius_m: float = ROBOT_RADIUS_M,
    canvas: int = CANVAS,
    pool: int = 1,
) -> np.ndarray:
    """The six channels on the ``canvas x canvas`` canvas, float32 in {0, 1}.

    Args:
        grid: The occupancy grid.
        explorable: ``(H, W)`` boolean explorable mask (e.g. ``plan.reachable``).
        pose: Robot pose ``(x, y, theta)``, metres and radians.
        trajectory_xy: ``(T, 2)`` past robot positions in metres, oldest first.
        frontier: ``(H, W)`` boolean frontier mask (:func:`~.frontiers.frontier_mask`).
        robot_radius_m: Radius of the robot-position disc, metres.
        canvas: Side of the square canvas, cells.
        pool: A further max-pooling factor (a divisor of ``canvas``): the result equals
            ``max_pool(critic_channels(...), pool)`` exactly, computed on the boolean masks in
            one pass (the full float canvas is never built; the exploration env's pooled map
            observation uses it).

    Returns:
        ``(6, canvas // pool, canvas // pool)`` float32, channels in :data:`CHANNELS` order.

    Raises:
        ValueError: ``explorable`` or ``frontier`` does not have the grid's shape, or ``pool``
            is not a positive divisor of ``canvas``.
    """
    if isinstance(pool, bool) or not isinstance(pool, int | np.integer) or pool < 1:
        raise ValueError(f"critic_channels: pool must be an integer >= 1, got {pool!r}")
    if canvas % pool:
        raise ValueError(f"critic_channels: pool {pool} does not divide the canvas {canvas}")
    for name, arr in (("explorable", explorable), ("frontier", frontier)):
        if np.shape(arr) != grid.shape:
            raise ValueError(
                f"critic_channels: {name} has shape {np.shape(arr)}, the grid has {grid.shape}"
            )
    stack = np.stack(
        [
            grid.occupied,
            np.asarray(frontier, dtype=bool),
            robot_mask(grid, pose, robot_radius_m),
            trajectory_mask(grid, trajectory_xy),
            grid.known,
            np.asarray(explorable, dtype=bool),
        ]
    )
    # Pooling by k (to fit the canvas) and then by ``pool`` is one pooling by k * pool: both pad
    # with zeros at the far sides, and the blocks nest.
    k = canvas_factor(grid.shape, canvas) * int(pool)
    if k > 1:
        stack = max_pool(stack, k)
    side = canvas // int(pool)
    out = np.zeros((len(CHANNELS), side, side), dtype=np.float32)
    h, w = stack.shape[1:]
    out[:, :h, :w] = stack
    return out
