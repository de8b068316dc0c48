"""ARiADNE's global policy for one robot (registry name ``ariadne``).

ARiADNE is Cao et al., "ARiADNE: A Reinforcement learning approach using Attention-based Deep
Networks for Exploration", ICRA 2023 (code: github.com/marmotlab/ARiADNE). It plans on a
*viewpoint graph* of the known free space: candidate viewpoints on a regular lattice, each with
its utility (the frontier it would observe), joined by collision-free edges to their nearest
neighbours; an attention encoder (attention masked by the graph's adjacency) embeds every node,
and a pointer decoder, the current node's embedding attending over the graph, picks the
neighbouring viewpoint to move to. Here:

- **viewpoint graph** (:func:`build_viewpoint_graph`, from ``info["known_map"]`` alone):
  viewpoints at the centres of every ``step``-th cell of the grid, ``step = round(spacing_m /
  resolution)`` (default ``spacing_m = 1.0`` m: every 20th cell of 5 cm, starting at cell
  ``step // 2`` of the grid), kept where the cell is traversable (known free, outside the local
  policy's inflation band: ``info["known_map"]["traversable"]``), so no node is in an unknown or
  occupied cell. Node 0 is the robot's node, at its position (or, when its cell is not
  traversable, at the nearest traversable cell centre, as the RRT of
  :mod:`~cso_tutorial.exploration.rrt`); it is ARiADNE's current node. At most ``max_nodes``
  (default 256) nodes are kept: the robot's node and the lattice nodes nearest to it (straight
  line), the farthest dropped;
- **utility**: the number of frontier cells visible from the node within ``sensor_range_m``
  (default the env's frontier-entropy radius ``r_info_m``, 2 m). Frontier cells are traversable
  cells 4-adjacent to an unknown cell (the known map has no separate occupied layer, so the
  traversable map stands for known free: free cells in a wall's inflation band are not counted).
  A cell is visible when the straight segment from the node to its centre, sampled at most a
  cell apart, stays in traversable cells: a conservative line of sight (the inflation band near
  walls blocks it too), computed for all node-cell pairs at once with numpy;
- **edges**: between nodes at most ``edge_m`` apart (default 1.5 m: the 8 lattice neighbours at
  1 m spacing) whose straight segment, sampled half a cell apart, stays in traversable cells;
  each node keeps its ``k`` nearest (ARiADNE's ``k = 20``), itself first (slot 0, distance 0);
- **node features** (:data:`FEATURES`): ``(x, y)`` relative to the robot / ``POS_SCALE_M``
  (10 m), utility / ``UTILITY_SCALE`` (100 cells), and ARiADNE's guidepost bit: 1 on the robot's
  node and on a lattice node whose ``spacing_m`` square holds a point of the robot's trajectory
  (the poses of every local step so far, from ``info["local_curve"]``);
- **network** (:class:`AriadneActor`): a linear embedding, ``layers`` transformer encoder layers
  whose self-attention is masked by the adjacency (each node attends to its ``k`` neighbours,
  itself included), a decoder layer in which the current node's embedding attends over all
  nodes, and ARiADNE's pointer: logits ``C tanh(q . k_j / sqrt(d))`` (``C = 10``) over the
  current node's neighbour slots. Small: width 32, 4 heads, 2 encoder layers (ARiADNE: 128,
  8 heads, 6 layers). The action is a neighbour *slot* of the robot's node; slot 0 (staying) is
  legal only when the robot's node has no neighbour;
- **execution in the shared env** (the documented deviation): ARiADNE moves to the chosen
  neighbour and re-decides when it gets there; here, as every other policy of the comparison, a
  decision happens every 25 local steps and the env's action is a frontier row, so the chosen
  viewpoint maps to the *reachable* frontier row (finite ``info["frontier_distance_m"]``, in
  the valid-distance mask or not) whose goal point ``info["frontier_xy"]`` is nearest to it in
  a straight line; rows within ``tie_tol_m`` (5 cm) of the nearest tie and the smallest
  geodesic distance wins, then the lowest row (:func:`viewpoint_to_frontier_row`);
- **training** (:func:`train_ariadne`, :mod:`~.comparators`): ARiADNE trains with discrete SAC
  (soft Q-networks over the same graph encoder); we train with this project's PPO
  (:func:`~.ppo.ppo_update`), in the decision-level model, with the CSO runs' scenes, curriculum,
  ``"area"`` reward (0.01 per metre driven) and semi-MDP discount, so the comparison differs in
  the policy only. The critic (:class:`AriadneCritic`) is a state-value network with its own
  encoder over the same graph (it reads no privileged map). Per-decision observations are padded
  tensors (:func:`graph_obs`): ``nodes`` ``(max_nodes, 4)``, ``node_mask`` ``(max_nodes,)``,
  ``neighbors`` ``(max_nodes, k)`` (the index table) and ``neighbor_mask``; a batch is trimmed
  to its largest graph before the network runs.

What else differs from ARiADNE: the lattice is not refreshed incrementally (it is rebuilt from
each decision's map), the utility counts frontier *cells* (ARiADNE: frontier points of its
coarser map) with the conservative line of sight above, no finishing bonus (the env's
reward), and ARiADNE's position encoding and its long-horizon sparse trajectory
(guidepost) are reduced to the guidepost bit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..exploration.observation import UNREACHABLE_M
from ..settings import data_dir
from .comparators import (
    Card,
    CheckpointPolicy,
    ComparatorTrainConfig,
    ComparatorTraining,
    check_int,
    check_real,
    load_comparator,
)
from .masks import MaskedCategorical
from .ppo import PPOConfig

#: Registry name, checkpoint kind, and where the default checkpoint lives (under ``data/``).
NAME, KIND = "ariadne", "ariadne-ppo"
SHIPPED_CHECKPOINT = "checkpoints/ariadne"
#: Node feature columns.
FEATURES = ("x", "y", "utility", "guidepost")
#: Feature scales: positions relative to the robot / 10 m, utilities / 100 frontier cells.
POS_SCALE_M, UTILITY_SCALE = 10.0, 100.0
#: Defaults of the viewpoint graph.
SPACING_M, EDGE_M, K_NEIGHBORS, MAX_NODES = 1.0, 1.5, 20, 256
#: Straight-line distances (m) to the viewpoint within this of the nearest count as tied.
TIE_TOL_M = 0.05
#: ARiADNE's pointer logit clip ``C`` of ``C tanh(.)``.
POINTER_CLIP = 10.0
#: Keys of the stored observation.
OBS_KEYS = ("nodes", "node_mask", "neighbors", "neighbor_mask")
TRAIN_HINT = (
    "train one with `python -m cso_tutorial train-comparator ariadne` or pass checkpoint=..."
)


def default_checkpoint() -> Path:
    """The default checkpoint folder, ``data/checkpoints/ariadne``."""
    return data_dir() / SHIPPED_CHECKPOINT


# ----------------------------------------------------------------------------------------------
# The viewpoint graph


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


def action_mask(neighbor_mask: torch.Tensor) -> torch.Tensor:
    """``(B, k)`` legal slots of the robot's node (node 0): its neighbours, or slot 0 (stay)
    when it has none."""
    slots = neighbor_mask[:, 0].clone()
    has = slots[:, 1:].any(-1)
    slots[:, 0] = ~has
    return slots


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


# ----------------------------------------------------------------------------------------------
# The network


@dataclass
class AriadneAgentConfig:
    """Everything needed to rebuild an :class:`AriadneAgent` (stored as the checkpoint's JSON)."""

    hidden: int = 32
    """embedding width (ARiADNE: 128)"""
    heads: int = 4
    """attention heads (ARiADNE: 8); must divide ``hidden``"""
    layers: int = 2
    """encoder layers of the actor (ARiADNE: 6)"""
    critic_layers: int = 1
    """encoder layers of the critic"""
    graph: GraphConfig = field(default_factory=GraphConfig)
    """how the viewpoint graph is built"""

    def __post_init__(self) -> None:
        check_int("hidden", self.hidden, 1)
        check_int("heads", self.heads, 1)
        check_int("layers", self.layers, 1)
        check_int("critic_layers", self.critic_layers, 1)
        if self.hidden % self.heads:
            raise ValueError(f"heads must divide hidden, got heads={self.heads!r}")
        if not isinstance(self.graph, GraphConfig):
            raise ValueError(f"graph must be a GraphConfig, got {type(self.graph).__name__}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> AriadneAgentConfig:
        """Inverse of :meth:`to_dict`; unknown or missing fields raise ValueError."""
        try:
            d = dict(d)
            d["graph"] = GraphConfig(**d["graph"])
            return cls(**d)
        except (KeyError, TypeError) as err:
            raise ValueError(f"agent config needs ARiADNE's fields: {err}") from err


def _trim(obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The observation (batched) cut to its largest graph; neighbours as int64."""
    n = max(int(torch.as_tensor(obs["node_mask"]).sum(-1).max()), 1)
    return {
        "nodes": torch.as_tensor(obs["nodes"])[:, :n].float(),
        "node_mask": torch.as_tensor(obs["node_mask"])[:, :n].bool(),
        "neighbors": torch.as_tensor(obs["neighbors"])[:, :n].long(),
        "neighbor_mask": torch.as_tensor(obs["neighbor_mask"])[:, :n].bool(),
    }


def _batched(obs) -> dict[str, torch.Tensor]:
    out = {
        k: torch.as_tensor(np.asarray(obs[k]) if not torch.is_tensor(obs[k]) else obs[k])
        for k in OBS_KEYS
    }
    if out["nodes"].ndim == 2:
        out = {k: v[None] for k, v in out.items()}
    return out


def adjacency(neighbors: torch.Tensor, neighbor_mask: torch.Tensor, n: int) -> torch.Tensor:
    """``(B, N, N)`` bool: node ``a`` may attend to ``b`` (``b`` in ``a``'s neighbour table)."""
    b = neighbors.shape[0]
    adj = torch.zeros(b, n, n + 1, dtype=torch.bool)  # unused slots go to the extra column n
    adj.scatter_(2, torch.where(neighbor_mask, neighbors, n), True)
    adj = adj[..., :n]
    # a padded row would attend to nothing: let it attend to itself
    eye = torch.eye(n, dtype=torch.bool)[None]
    return adj | (eye & ~adj.any(-1, keepdim=True))


class EncoderLayer(nn.Module):
    """A transformer encoder layer (post-norm, as ARiADNE's) with masked self-attention."""

    def __init__(self, hidden: int, heads: int) -> None:
        super().__init__()
        self.attn = nn.MultiheadAttention(hidden, heads, batch_first=True)
        self.norm1, self.norm2 = nn.LayerNorm(hidden), nn.LayerNorm(hidden)
        self.ff = nn.Sequential(
            nn.Linear(hidden, 2 * hidden), nn.ReLU(), nn.Linear(2 * hidden, hidden)
        )

    def forward(self, x: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
        heads = self.attn.num_heads
        mask = ~allowed.repeat_interleave(heads, dim=0)  # True: not allowed
        h, _ = self.attn(x, x, x, attn_mask=mask, need_weights=False)
        x = self.norm1(x + h)
        return self.norm2(x + self.ff(x))


class GraphEncoder(nn.Module):
    """Linear embedding of the node features and adjacency-masked attention layers."""

    def __init__(self, hidden: int, heads: int, layers: int) -> None:
        super().__init__()
        self.embed = nn.Linear(len(FEATURES), hidden)
        self.layers = nn.ModuleList(EncoderLayer(hidden, heads) for _ in range(layers))

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        x = self.embed(obs["nodes"])
        allowed = adjacency(obs["neighbors"], obs["neighbor_mask"], x.shape[1])
        for layer in self.layers:
            x = layer(x, allowed)
        return x


class AriadneActor(nn.Module):
    """Encoder + ARiADNE's decoder: the current node (node 0) attends over all nodes, then a
    pointer scores its neighbour slots: ``(B, k)`` logits (unmasked)."""

    def __init__(self, config: AriadneAgentConfig) -> None:
        super().__init__()
        h = config.hidden
        self.encoder = GraphEncoder(h, config.heads, config.layers)
        self.decoder = nn.MultiheadAttention(h, config.heads, batch_first=True)
        self.norm = nn.LayerNorm(h)
        self.query = nn.Linear(h, h, bias=False)
        self.key = nn.Linear(h, h, bias=False)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        enc = self.encoder(obs)  # (B, N, h)
        current = enc[:, :1]
        g, _ = self.decoder(
            current, enc, enc, key_padding_mask=~obs["node_mask"], need_weights=False
        )
        q = self.query(self.norm(current + g))  # (B, 1, h)
        nb = obs["neighbors"][:, 0]  # (B, k)
        keys = self.key(torch.gather(enc, 1, nb[..., None].expand(-1, -1, enc.shape[-1])))
        u = (keys * q).sum(-1) / math.sqrt(enc.shape[-1])
        return POINTER_CLIP * torch.tanh(u)


class AriadneCritic(nn.Module):
    """``V(s)``: an encoder over the same graph; the current node's embedding and the mean of
    all node embeddings through an MLP."""

    def __init__(self, config: AriadneAgentConfig) -> None:
        super().__init__()
        h = config.hidden
        self.encoder = GraphEncoder(h, config.heads, config.critic_layers)
        self.head = nn.Sequential(nn.Linear(2 * h, h), nn.ReLU(), nn.Linear(h, 1))

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        enc = self.encoder(obs)
        m = obs["node_mask"][..., None].float()
        mean = (enc * m).sum(1) / m.sum(1).clamp(min=1.0)
        return self.head(torch.cat([enc[:, 0], mean], -1))[:, 0]


class AriadneAgent(nn.Module):
    """ARiADNE's actor and a value critic (the interface :func:`~.ppo.ppo_update` trains); the
    action is a neighbour slot of the robot's node."""

    def __init__(self, config: AriadneAgentConfig | None = None) -> None:
        super().__init__()
        self.config = config or AriadneAgentConfig()
        if not isinstance(self.config, AriadneAgentConfig):
            raise ValueError(
                f"config must be an AriadneAgentConfig, got {type(self.config).__name__}"
            )
        self.actor = AriadneActor(self.config)
        self.critic = AriadneCritic(self.config)

    def distribution(self, obs) -> MaskedCategorical:
        o = _trim(_batched(obs))
        return MaskedCategorical(self.actor(o), action_mask(o["neighbor_mask"]))

    def get_value(self, obs) -> torch.Tensor:
        return self.critic(_trim(_batched(obs)))

    def get_action_and_value(self, obs, action=None, generator=None):
        dist = self.distribution(obs)
        if action is None:
            action = dist.sample(generator)
        return action, dist.log_prob(action), dist.entropy(), self.get_value(obs)

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True, generator: torch.Generator | None = None) -> int:
        """The neighbour slot for one observation; the critic is not run."""
        dist = self.distribution(obs)
        return int(dist.mode()[0] if deterministic else dist.sample(generator)[0])


def load_ariadne(folder: str | Path) -> tuple[AriadneAgent, dict]:
    """The agent of an ARiADNE checkpoint folder (eval mode) and its ``config.json``."""
    return load_comparator(folder, KIND, AriadneAgent, AriadneAgentConfig)


# ----------------------------------------------------------------------------------------------
# The policy


class AriadnePolicy(CheckpointPolicy):
    """The learned ARiADNE global policy of a checkpoint: a neighbouring viewpoint of the robot's
    node, executed as the nearest reachable frontier row (:func:`viewpoint_to_frontier_row`).

    Args:
        checkpoint: checkpoint folder; default ``data/checkpoints/ariadne``.
        deterministic: the most probable neighbour (True) or a sample.
        seed: seeds the sampling when ``deterministic`` is False.

    Attributes:
        last_graph: the last decision's :class:`ViewpointGraph`.
        last_viewpoint: the last decision's chosen viewpoint ``(x, y)``, metres.

    Raises:
        FileNotFoundError: the folder has no ``config.json`` (the message names the command that
            trains one).
        ValueError: a bad argument, or a checkpoint that is not ARiADNE's.
    """

    name = NAME

    label = "ARiADNE"
    train_hint = TRAIN_HINT

    def default_folder(self) -> Path:
        return default_checkpoint()

    def load(self, folder: Path) -> tuple[nn.Module, dict]:
        return load_ariadne(folder)

    def reset(self) -> None:
        self.generator = torch.Generator().manual_seed(self.seed or 0)
        self.trail = np.zeros((0, 2))
        self.last_graph: ViewpointGraph | None = None
        self.last_viewpoint: tuple[float, float] | None = None

    def select(self, obs: dict, info: dict) -> int:
        d = np.asarray(info["frontier_distance_m"], dtype=np.float64)
        if not (np.isfinite(d) & (d < UNREACHABLE_M)).any():
            raise ValueError("no reachable frontier in the observation: the episode is over")
        self.trail = np.concatenate([self.trail, trail_points(info)])
        gc = self.agent.config.graph
        graph = build_viewpoint_graph(info["known_map"], gc, self.trail)
        slot = self.agent.act(graph_obs(graph, gc.max_nodes), self.deterministic, self.generator)
        xy = graph.xy[int(graph.neighbors[0, slot])]
        self.last_graph, self.last_viewpoint = graph, (float(xy[0]), float(xy[1]))
        return viewpoint_to_frontier_row(xy, info)


def make_ariadne_policy(
    seed: int | None = None,
    checkpoint: str | Path | None = None,
    deterministic: bool = True,
) -> AriadnePolicy:
    """Registry factory: ``make_policy("ariadne", seed=..., checkpoint=..., deterministic=...)``."""
    return AriadnePolicy(checkpoint=checkpoint, deterministic=deterministic, seed=seed)


# ----------------------------------------------------------------------------------------------
# Training


def default_ppo() -> PPOConfig:
    """PPO settings of the ARiADNE runs (ARiADNE trains with discrete SAC, learning rate 1e-5,
    so none of these are its own): learning rate 1e-4 (constant) for actor and critic, value
    coefficient 0.5, entropy 0.01, 4 epochs of 4 minibatches of graphs of similar size, clip 0.2,
    gradient norm 0.5 per network, gamma 0.99, GAE 0.95."""
    return PPOConfig(
        num_envs=1,
        learning_rate=1e-4,
        critic_lr_scale=1.0,
        anneal_lr=False,
        gamma=0.99,
        gae_lambda=0.95,
        num_minibatches=4,
        update_epochs=4,
        clip_coef=0.2,
        anneal_clip=False,
        clip_vloss=True,
        ent_coef=0.01,
        vf_coef=0.5,
        max_grad_norm=0.5,
        clip_grad_per_network=True,
        bucket_minibatches=True,
    )


class AriadneEpisodeAdapter:
    """ARiADNE's view of a training episode (:mod:`.rollout`): the viewpoint graph of the known
    map and the trail so far, the action a neighbour slot of the robot's node, executed as
    :func:`viewpoint_to_frontier_row`."""

    value_keys = OBS_KEYS

    def __init__(self, graph_config) -> None:
        self.gc = graph_config

    def reset(self, obs: dict, info: dict) -> None:
        self.trail = np.zeros((0, 2))
        self.graph = None

    def observe(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        self.trail = np.concatenate([self.trail, trail_points(info)])
        self.graph = build_viewpoint_graph(info["known_map"], self.gc, self.trail)
        return graph_obs(self.graph, self.gc.max_nodes)

    def env_action(self, action: torch.Tensor, info: dict) -> int:
        slot = int(self.graph.neighbors[0, int(action[0])])
        return viewpoint_to_frontier_row(self.graph.xy[slot], info)

    def final_obs(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        trail = np.concatenate([self.trail, trail_points(info)])
        return graph_obs(
            build_viewpoint_graph(info["known_map"], self.gc, trail), self.gc.max_nodes
        )


def _adapter(config: ComparatorTrainConfig, agent: AriadneAgent) -> AriadneEpisodeAdapter:
    return AriadneEpisodeAdapter(agent.config.graph)


CARD = Card(
    title="ARiADNE (viewpoint graph, attention encoder, pointer decoder), trained with PPO",
    paper=(
        'Cao et al., "ARiADNE: A Reinforcement learning approach using Attention-based Deep '
        'Networks for Exploration", ICRA 2023'
    ),
    summary=(
        "An attention encoder (masked by the graph's adjacency) over a viewpoint lattice of the "
        "known free space (1 m spacing, utilities = visible frontier cells, guidepost bits) and "
        "a pointer decoder choosing a neighbouring viewpoint of the robot's node, executed as "
        "the nearest reachable frontier (straight line, ties by geodesic distance); trained "
        "with PPO (ARiADNE: discrete SAC) on the CSO runs' reward. Differences from the paper "
        "are listed in `cso_tutorial/cso/ariadne.py`."
    ),
    load='`make_policy("ariadne", checkpoint=<this folder>)` loads it '
    "(`data/checkpoints/ariadne` is the default).",
)


#: How :func:`train_ariadne` trains: this network, adapter and card, and its paper's defaults.
TRAINING = ComparatorTraining(
    module=__name__,
    function="train_ariadne",
    imports={
        "AriadneAgentConfig": __name__,
        "GraphConfig": __name__,
        "PPOConfig": "cso_tutorial.cso.ppo",
    },
    kind=KIND,
    agent_cls=AriadneAgent,
    agent_config_cls=AriadneAgentConfig,
    default_agent=AriadneAgentConfig,
    default_ppo=default_ppo,
    adapter_fn=_adapter,
    card=CARD,
    defaults={},
)


def train_ariadne(episodes: int, seed: int, out: str | Path, workers: int = 1, **options) -> Path:
    """Train ARiADNE with PPO in the decision-level model (:mod:`~.comparators`); the
    arguments are :meth:`~.comparators.ComparatorTraining.train`'s.

    The episode settings are those of the CSO runs (curriculum, random starts, the ``"area"``
    reward with 0.01 per metre driven, the semi-MDP discount 0.998 per local step); the network
    :class:`AriadneAgentConfig`, PPO :func:`default_ppo`. The checkpoint's default folder is
    ``data/checkpoints/ariadne``.
    """
    return TRAINING.train(episodes, seed, out, workers, **options)
