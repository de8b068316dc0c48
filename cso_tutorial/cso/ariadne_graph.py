"""ARiADNE's viewpoint graph: the lattice of viewpoints of the known free space, their
utilities and guideposts, the collision-free neighbour table, the padded observation the network
reads, and how a chosen viewpoint becomes the env's frontier row.

The construction is described in :mod:`~.ariadne` (where the policy and its training live);
:mod:`~.ariadne_net` is the network that reads :func:`graph_obs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from ..exploration.observation import UNREACHABLE_M
from .comparators import check_int, check_real

#: Node feature columns.
FEATURES = ("x", "y", "utility", "guidepost")
#: Feature scales: positions relative to the robot / 10 m, utilities / 100 frontier cells.
POS_SCALE_M, UTILITY_SCALE = 10.0, 100.0
#: Defaults of the viewpoint graph.
SPACING_M, EDGE_M, K_NEIGHBORS, MAX_NODES = 1.0, 1.5, 20, 256
#: Straight-line distances (m) to the viewpoint within this of the nearest count as tied.
TIE_TOL_M = 0.05
#: Keys of the stored observation.
OBS_KEYS = ("nodes", "node_mask", "neighbors", "neighbor_mask")


@dataclass
class GraphConfig:
    """How the viewpoint graph is built (every field checked; ValueError naming it)."""

    spacing_m: float = SPACING_M
    """lattice spacing, metres (rounded to a whole number of cells, at least 1)"""
    edge_m: float = EDGE_M
    """longest edge, metres"""
    k: int = K_NEIGHBORS
    """neighbour slots per node, itself included (ARiADNE: 20)"""
    max_nodes: int = MAX_NODES
    """most nodes kept (the robot's and the nearest lattice nodes)"""
    sensor_range_m: float | None = None
    """utility range, metres; None: the env's ``r_info_m``"""

    def __post_init__(self) -> None:
        check_real("spacing_m", self.spacing_m, 0.0, math.inf, low_open=True)
        check_real("edge_m", self.edge_m, 0.0, math.inf, low_open=True)
        check_int("k", self.k, 2)
        check_int("max_nodes", self.max_nodes, 2)
        if self.sensor_range_m is not None:
            check_real("sensor_range_m", self.sensor_range_m, 0.0, math.inf, low_open=True)


@dataclass
class ViewpointGraph:
    """One decision's viewpoint graph (node 0 is the robot's node).

    Attributes:
        xy: ``(N, 2)`` node positions, metres.
        utility: ``(N,)`` visible frontier cells per node.
        guidepost: ``(N,)`` bool, on the robot's trajectory (and the robot's node).
        neighbors: ``(N, k)`` neighbour indices, slot 0 the node itself; unused slots are 0.
        neighbor_mask: ``(N, k)`` bool, the used slots.
    """

    xy: np.ndarray
    utility: np.ndarray
    guidepost: np.ndarray
    neighbors: np.ndarray
    neighbor_mask: np.ndarray

    @property
    def n(self) -> int:
        return len(self.xy)

    def edges(self) -> set[tuple[int, int]]:
        """The undirected edges ``(a, b)``, ``a < b``, of the neighbour table."""
        out = set()
        for a in range(self.n):
            for b in self.neighbors[a][self.neighbor_mask[a]]:
                if int(b) != a:
                    out.add((min(a, int(b)), max(a, int(b))))
        return out


def _cells(xy: np.ndarray, origin, res: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell indices ``(i, j)`` of world points ``(..., 2)`` (row from y, column from x)."""
    i = np.floor((xy[..., 1] - origin[1]) / res).astype(np.int64)
    j = np.floor((xy[..., 0] - origin[0]) / res).astype(np.int64)
    return i, j


def _segments_free(
    trav: np.ndarray, a: np.ndarray, b: np.ndarray, origin, res: float, spacing: float
) -> np.ndarray:
    """``(P,)`` bool: segments ``a[p] -> b[p]`` (``(P, 2)``) whose points, sampled at most
    ``spacing`` metres apart (ends included), all lie in traversable cells of the grid."""
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    longest = float(np.hypot(*(b - a).T).max())
    m = max(math.ceil(longest / spacing), 1)
    t = np.linspace(0.0, 1.0, m + 1)
    out = np.ones(len(a), dtype=bool)
    h, w = trav.shape
    for start in range(0, len(a), 4096):  # chunks bound the (P, m + 1) temporaries
        sl = slice(start, start + 4096)
        pts = a[sl, None, :] + t[None, :, None] * (b[sl] - a[sl])[:, None, :]
        i, j = _cells(pts, origin, res)
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        ok = np.zeros(i.shape, dtype=bool)
        ok[inside] = trav[i[inside], j[inside]]
        out[sl] = ok.all(axis=1)
    return out


def frontier_cells(traversable: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: traversable cells with an unknown 4-neighbour (in the grid)."""
    u = np.asarray(unknown, dtype=bool)
    near = np.zeros_like(u)
    near[1:] |= u[:-1]
    near[:-1] |= u[1:]
    near[:, 1:] |= u[:, :-1]
    near[:, :-1] |= u[:, 1:]
    return np.asarray(traversable, dtype=bool) & near


def _robot_xy(trav: np.ndarray, pose, origin, res: float) -> tuple[float, float]:
    """The robot's node: its position if its cell is traversable, else the nearest traversable
    cell centre (its position when no cell is traversable)."""
    x, y = float(pose[0]), float(pose[1])
    i, j = _cells(np.array([x, y]), origin, res)
    h, w = trav.shape
    if 0 <= i < h and 0 <= j < w and trav[i, j]:
        return x, y
    ii, jj = np.nonzero(trav)
    if ii.size == 0:
        return x, y
    cx, cy = origin[0] + (jj + 0.5) * res, origin[1] + (ii + 0.5) * res
    k = int(np.argmin((cx - x) ** 2 + (cy - y) ** 2))
    return float(cx[k]), float(cy[k])


def build_viewpoint_graph(
    known_map: dict, config: GraphConfig | None = None, trail: np.ndarray | None = None
) -> ViewpointGraph:
    """The viewpoint graph of a decision's ``info["known_map"]`` (see the module docstring).

    Args:
        known_map: ``pose``, ``traversable``, ``unknown``, ``origin``, ``resolution``,
            ``r_info_m`` (the env's ``info["known_map"]``).
        config: lattice, edges, ``k``, ``max_nodes`` and utility range.
        trail: ``(T, 2)`` world points of the robot's trajectory (guideposts), or None.
    """
    config = config or GraphConfig()
    trav = np.asarray(known_map["traversable"], dtype=bool)
    unknown = np.asarray(known_map["unknown"], dtype=bool)
    res = float(known_map["resolution"])
    origin = (float(known_map["origin"][0]), float(known_map["origin"][1]))
    step = max(int(round(config.spacing_m / res)), 1)
    spacing = step * res
    robot = np.array(_robot_xy(trav, known_map["pose"], origin, res))

    # Lattice nodes on traversable cells, nearest to the robot first.
    ii, jj = np.nonzero(trav[step // 2 :: step, step // 2 :: step])
    ii, jj = ii * step + step // 2, jj * step + step // 2
    lattice = np.stack([origin[0] + (jj + 0.5) * res, origin[1] + (ii + 0.5) * res], axis=1)
    d = np.hypot(*(lattice - robot).T)
    keep = np.lexsort((np.arange(len(d)), d))[: config.max_nodes - 1]  # ties: lattice order
    xy = np.concatenate([robot[None], lattice[keep]])
    n = len(xy)

    # Utility: frontier cells in range with a traversable line of sight.
    radius = config.sensor_range_m
    radius = float(known_map["r_info_m"]) if radius is None else radius
    fi, fj = np.nonzero(frontier_cells(trav, unknown))
    fxy = np.stack([origin[0] + (fj + 0.5) * res, origin[1] + (fi + 0.5) * res], axis=1)
    utility = np.zeros(n, dtype=np.int64)
    if len(fxy):
        dist = np.hypot(xy[:, None, 0] - fxy[None, :, 0], xy[:, None, 1] - fxy[None, :, 1])
        a_idx, f_idx = np.nonzero(dist <= radius + 1e-9)
        seen = _segments_free(trav, xy[a_idx], fxy[f_idx], origin, res, res)
        utility = np.bincount(a_idx[seen], minlength=n)

    # Edges: within edge_m, collision-free; k nearest, self first.
    dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    a_idx, b_idx = np.nonzero(np.triu(dist <= config.edge_m + 1e-9, 1))
    free = _segments_free(trav, xy[a_idx], xy[b_idx], origin, res, 0.5 * res)
    adj = np.zeros((n, n), dtype=bool)
    adj[a_idx[free], b_idx[free]] = adj[b_idx[free], a_idx[free]] = True
    neighbors = np.zeros((n, config.k), dtype=np.int64)
    neighbor_mask = np.zeros((n, config.k), dtype=bool)
    for a in range(n):
        nb = np.flatnonzero(adj[a])
        nb = nb[np.lexsort((nb, dist[a, nb]))][: config.k - 1]
        neighbors[a, 0], neighbor_mask[a, 0] = a, True
        neighbors[a, 1 : 1 + len(nb)] = nb
        neighbor_mask[a, 1 : 1 + len(nb)] = True

    # Guideposts: lattice nodes whose spacing square holds a trajectory point.
    guidepost = np.zeros(n, dtype=bool)
    guidepost[0] = True
    if trail is not None and len(trail):
        trail = np.asarray(trail, dtype=np.float64).reshape(-1, 2)
        key = np.floor((trail - np.asarray(origin)) / spacing).astype(np.int64)
        visited = {(int(a), int(b)) for a, b in key}
        node_key = np.floor((xy[1:] - np.asarray(origin)) / spacing).astype(np.int64)
        guidepost[1:] = [(int(a), int(b)) in visited for a, b in node_key]
    return ViewpointGraph(xy, utility, guidepost, neighbors, neighbor_mask)


def graph_obs(graph: ViewpointGraph, max_nodes: int) -> dict[str, torch.Tensor]:
    """The padded observation ``(1, ...)`` of a graph: ``nodes`` ``(1, max_nodes, 4)`` (the
    :data:`FEATURES`), ``node_mask``, ``neighbors`` ``(1, max_nodes, k)`` (int16) and
    ``neighbor_mask``."""
    n, k = graph.neighbors.shape
    if n > max_nodes:
        raise ValueError(f"graph has {n} nodes, more than max_nodes={max_nodes}")
    nodes = torch.zeros(1, max_nodes, len(FEATURES))
    rel = (graph.xy - graph.xy[0]) / POS_SCALE_M
    nodes[0, :n, 0:2] = torch.from_numpy(rel).float()
    nodes[0, :n, 2] = torch.from_numpy(graph.utility / UTILITY_SCALE).float()
    nodes[0, :n, 3] = torch.from_numpy(graph.guidepost.astype(np.float32))
    node_mask = torch.zeros(1, max_nodes, dtype=torch.bool)
    node_mask[0, :n] = True
    neighbors = torch.zeros(1, max_nodes, k, dtype=torch.int16)
    neighbors[0, :n] = torch.from_numpy(graph.neighbors.astype(np.int16))
    neighbor_mask = torch.zeros(1, max_nodes, k, dtype=torch.bool)
    neighbor_mask[0, :n] = torch.from_numpy(graph.neighbor_mask)
    return {
        "nodes": nodes,
        "node_mask": node_mask,
        "neighbors": neighbors,
        "neighbor_mask": neighbor_mask,
    }


def viewpoint_to_frontier_row(xy, info: dict, tie_tol_m: float = TIE_TOL_M) -> int:
    """The reachable frontier row whose goal point is nearest (straight line) to ``xy``; rows
    within ``tie_tol_m`` tie and the smallest geodesic distance wins, then the lowest row.

    Raises:
        ValueError: no frontier is reachable.
    """
    d = np.asarray(info["frontier_distance_m"], dtype=np.float64)
    fxy = np.asarray(info["frontier_xy"], dtype=np.float64)
    reachable = np.isfinite(d) & (d < UNREACHABLE_M)
    if not reachable.any():
        raise ValueError(
            "no reachable frontier in info['frontier_distance_m']: the episode is over"
        )
    straight = np.where(reachable, np.hypot(fxy[:, 0] - xy[0], fxy[:, 1] - xy[1]), np.inf)
    tied = np.flatnonzero(straight <= straight.min() + tie_tol_m)
    return int(tied[np.argmin(d[tied])])


def trail_points(info: dict) -> np.ndarray:
    """``(T, 2)`` the robot's positions of the last global step (``info["local_curve"]``) and
    its pose now."""
    pose = np.asarray(info["known_map"]["pose"][:2], dtype=np.float64)[None]
    curve = info.get("local_curve")
    if curve and len(curve.get("x", ())):
        pts = np.stack([np.asarray(curve["x"], float), np.asarray(curve["y"], float)], axis=1)
        return np.concatenate([pts, pose])
    return pose
