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

The code: the viewpoint graph and its observation in :mod:`~.ariadne_graph`, the network and
the agent in :mod:`~.ariadne_net`; here the policy, the training episode's adapter and the
training, and every name of the three importable from here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..exploration.observation import UNREACHABLE_M
from ..settings import data_dir
from .ariadne_graph import (
    EDGE_M,
    FEATURES,
    K_NEIGHBORS,
    MAX_NODES,
    OBS_KEYS,
    POS_SCALE_M,
    SPACING_M,
    TIE_TOL_M,
    UTILITY_SCALE,
    GraphConfig,
    ViewpointGraph,
    build_viewpoint_graph,
    frontier_cells,
    graph_obs,
    trail_points,
    viewpoint_to_frontier_row,
)
from .ariadne_net import (
    POINTER_CLIP,
    AriadneActor,
    AriadneAgent,
    AriadneAgentConfig,
    AriadneCritic,
    EncoderLayer,
    GraphEncoder,
    action_mask,
    adjacency,
)
from .comparator_config import comparator_ppo
from .comparators import (
    Card,
    CheckpointPolicy,
    ComparatorTrainConfig,
    ComparatorTraining,
    load_comparator,
)
from .ppo import PPOConfig

#: The ARiADNE API, importable from here (the graph lives in :mod:`~.ariadne_graph`, the
#: network in :mod:`~.ariadne_net`).
__all__ = [
    "CARD",
    "EDGE_M",
    "FEATURES",
    "KIND",
    "K_NEIGHBORS",
    "MAX_NODES",
    "NAME",
    "OBS_KEYS",
    "POINTER_CLIP",
    "POS_SCALE_M",
    "SHIPPED_CHECKPOINT",
    "SPACING_M",
    "TIE_TOL_M",
    "TRAINING",
    "TRAIN_HINT",
    "UTILITY_SCALE",
    "AriadneActor",
    "AriadneAgent",
    "AriadneAgentConfig",
    "AriadneCritic",
    "AriadneEpisodeAdapter",
    "AriadnePolicy",
    "EncoderLayer",
    "GraphConfig",
    "GraphEncoder",
    "ViewpointGraph",
    "action_mask",
    "adjacency",
    "build_viewpoint_graph",
    "default_checkpoint",
    "default_ppo",
    "frontier_cells",
    "graph_obs",
    "load_ariadne",
    "make_ariadne_policy",
    "train_ariadne",
    "trail_points",
    "viewpoint_to_frontier_row",
]

#: Registry name, checkpoint kind, and where the default checkpoint lives (under ``data/``).
NAME, KIND = "ariadne", "ariadne-ppo"
SHIPPED_CHECKPOINT = "checkpoints/ariadne"
TRAIN_HINT = (
    "train one with `python -m cso_tutorial train-comparator ariadne` or pass checkpoint=..."
)


def default_checkpoint() -> Path:
    """The default checkpoint folder, ``data/checkpoints/ariadne``."""
    return data_dir() / SHIPPED_CHECKPOINT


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

    Raises: as :class:`~.checkpoint_policy.CheckpointPolicy`.
    """

    name = NAME

    label = "ARiADNE"
    train_hint = TRAIN_HINT

    def default_folder(self) -> Path:
        return default_checkpoint()  # read at call time: tests point it elsewhere

    load = staticmethod(load_ariadne)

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
    return comparator_ppo(
        learning_rate=1e-4,
        critic_lr_scale=1.0,
        gae_lambda=0.95,
        ent_coef=0.01,
        vf_coef=0.5,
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
