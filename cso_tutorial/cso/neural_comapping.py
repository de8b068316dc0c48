"""NeuralCoMapping's global policy for one robot (registry name ``neural-comapping``).

NeuralCoMapping is Ye et al., "Multi-Robot Active Mapping via Neural Bipartite Graph Matching",
CVPR 2022 (code: github.com/siyandong/NeuralCoMapping). Each global step its multiplex graph
neural network scores every (robot, frontier) pair from a graph of frontier nodes, robot nodes
and the robots' history (past position) nodes, with the robot-frontier geodesic distances as edge
features; a differentiable matching (Sinkhorn) turns the scores into each robot's frontier
choice, and PPO trains it with a CNN critic over the map. The CSO paper builds on that actor and
adds two things, which this policy leaves out, so it is also the ablation that shows what they
are worth:

- **no frontier-entropy feature**: the node feature ``entropy`` (CSO's frontier-based entropy
  ``I``) is set to 0 on every node, so the actor sees positions, the frontier/path labels, the
  current-robot label and the distances only (NeuralCoMapping's node input is exactly
  ``(x, y, frontier, robot/history)``);
- **no valid-distance mask**: every *reachable* frontier is a legal action, not only those within
  ``delta_m`` of the nearest one. Reachability is read from the observation itself
  (:func:`reachable_mask`: a real frontier row whose edge to the current robot node is below
  :data:`~cso_tutorial.exploration.observation.UNREACHABLE_M`, i.e. a finite geodesic distance
  ``info["frontier_distance_m"]``), so training and acting use the same mask. The env drives to
  any reachable row, inside ``obs["action_mask"]`` or not (only a padded or unreachable row falls
  back to row 0 with ``info["invalid_action"]``), and the episode ends when no frontier is
  reachable, which is when ``obs["action_mask"]`` is all zero.

What matches the paper: the attention GNN over frontier and history nodes with geodesic edge
features (CSO's :class:`~.actor.GraphActor`: 3 layers, width 32, 4 heads, as NeuralCoMapping's
``desc_dim = 32`` and 3 layers), a masked softmax over frontiers, the CNN critic over the
6-channel map (NeuralCoMapping's layout, :class:`~.critic.CnnCritic`; its ``explorable`` channel
is the ground truth, as NeuralCoMapping's), and PPO with NeuralCoMapping's hyperparameters
(:func:`default_ppo`: actor learning rate 5e-4, critic at 0.05 of it, value-loss coefficient 3,
entropy 1e-4, 4 epochs, clip 0.2 on the ratio and the value, gradients clipped per network,
gamma 0.99, GAE 0.95).

What differs: one robot, so no bipartite matching (with one robot the Sinkhorn normalisation is
a softmax over its frontiers); one attention layer type over the joint graph (CSO's, with the
edge embedding in the logits and the messages) instead of separate intra- and inter-graph
layers; no goal-history nodes; Euclidean edges between the other node pairs (the env's
observation, as CSO's); a hard mask of unreachable frontiers instead of a large negative score;
the critic's channels scaled down for CPU training (:func:`default_agent`, as the CSO runs);
training in this project's generated scenes, reward and semi-MDP discount, identical to the CSO
runs (:mod:`~.comparators`), so that the ablation differs from CSO in the policy only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..exploration.observation import F_MAX, NODE_FEATURES, UNREACHABLE_M
from ..settings import data_dir
from .actor import ActorConfig
from .agents import CsoAgent, CsoAgentConfig
from .comparator_config import comparator_ppo
from .comparators import (
    Card,
    CheckpointPolicy,
    ComparatorTrainConfig,
    ComparatorTraining,
    load_comparator,
)
from .critic import CriticConfig
from .episodes import CsoEpisodeAdapter
from .graph import GRAPH_KEYS, GraphBatch, graph_from_obs
from .masks import MaskedCategorical
from .ppo import PPOConfig

#: Registry name, checkpoint kind, and where the default checkpoint lives (under ``data/``).
NAME, KIND = "neural-comapping", "neural-comapping-ppo"
SHIPPED_CHECKPOINT = "checkpoints/neural-comapping"
#: Columns of the node features the policy reads or zeroes.
ENTROPY, HISTORY = NODE_FEATURES.index("entropy"), NODE_FEATURES.index("history")
#: How to make the default checkpoint (named by the error when it is missing).
TRAIN_HINT = (
    "train one with `python -m cso_tutorial train-comparator neural-comapping` "
    "or pass checkpoint=..."
)


def default_checkpoint() -> Path:
    """The default checkpoint folder, ``data/checkpoints/neural-comapping``."""
    return data_dir() / SHIPPED_CHECKPOINT


def _tensor(value, dtype: torch.dtype) -> torch.Tensor:
    if isinstance(value, torch.Tensor):
        return value.to(dtype)
    return torch.as_tensor(np.asarray(value)).to(dtype)


def reachable_mask(obs: Mapping[str, np.ndarray | torch.Tensor]) -> torch.Tensor:
    """``([B,] F_MAX)`` bool: the frontier rows the robot can reach, from the observation alone.

    A row is reachable when it is a real node (``node_mask``) and its edge to the current robot
    node (the path row whose ``history`` feature is 1) is below ``UNREACHABLE_M``: the env writes
    the geodesic distance there, and ``UNREACHABLE_M`` for a frontier the FMM front never
    reaches or that is blacklisted. These are exactly the rows with a finite
    ``info["frontier_distance_m"]``, the rows the env drives to; it is never empty while
    ``obs["action_mask"]`` is not (the nearest reachable frontier is always valid).
    """
    nodes = _tensor(obs["nodes"], torch.float32)
    node_mask = _tensor(obs["node_mask"], torch.bool)
    edges = _tensor(obs["edges"], torch.float32)
    batched = nodes.ndim == 3
    if not batched:
        nodes, node_mask, edges = nodes[None], node_mask[None], edges[None]
    f = F_MAX
    robot_score = nodes[:, f:, HISTORY] * node_mask[:, f:]
    robot = f + robot_score.argmax(dim=1)  # (B,)
    to_robot = edges[torch.arange(len(robot)), robot, :f]  # (B, F)
    has_robot = robot_score.amax(dim=1) > 0
    mask = node_mask[:, :f] & (to_robot < UNREACHABLE_M) & has_robot[:, None]
    return mask if batched else mask[0]


def ncm_graph(obs: Mapping[str, np.ndarray | torch.Tensor]) -> GraphBatch:
    """The graph NeuralCoMapping's actor sees: the entropy feature zeroed and the action mask
    replaced by :func:`reachable_mask` (other keys, the map, are ignored)."""
    nodes = _tensor(obs["nodes"], torch.float32).clone()
    nodes[..., ENTROPY] = 0.0
    view = {
        "nodes": nodes,
        "node_mask": obs["node_mask"],
        "edges": obs["edges"],
        "action_mask": reachable_mask(obs),
    }
    return graph_from_obs(view)


@dataclass
class NcmAgentConfig(CsoAgentConfig):
    """Sizes of :class:`NeuralCoMappingAgent`: the GNN actor (no prior: NeuralCoMapping scores
    frontiers with the GNN alone) and the CNN critic."""

    def __post_init__(self) -> None:
        if not isinstance(self.actor, ActorConfig) or not isinstance(self.critic, CriticConfig):
            raise ValueError(
                "agent config needs an ActorConfig 'actor' and a CriticConfig 'critic'"
            )
        if self.actor.prior is not None:
            raise ValueError(
                f"NcmAgentConfig.actor.prior must be None (NeuralCoMapping has no base policy), "
                f"got {self.actor.prior!r}"
            )


def default_agent() -> NcmAgentConfig:
    """CSO's GNN actor (3 layers, width 32, 4 heads) and the CPU-sized critic of the CSO runs
    (:func:`~.train.default_agent`: widths 8, 16, 16, 16, 4 and linear 128, 64 against
    NeuralCoMapping's 64, 128, 128, 64, 16 and 512, 256)."""
    return NcmAgentConfig(critic=CriticConfig(widths=(8, 16, 16, 16, 4), hidden=(128, 64)))


def default_ppo() -> PPOConfig:
    """NeuralCoMapping's PPO (its ``arguments.py`` and ``algo/ppo.py``): actor lr 5e-4 (constant),
    critic lr x 0.05, value-loss coefficient 3, entropy 1e-4, 4 epochs, clip 0.2 on the ratio and
    on the value, gradient norm 0.5 per network, gamma 0.99, GAE lambda 0.95; 4 minibatches of
    graphs of similar size."""
    return comparator_ppo(
        learning_rate=5e-4,
        critic_lr_scale=0.05,
        gae_lambda=0.95,
        ent_coef=1e-4,
        vf_coef=3.0,
        clip_grad_per_network=True,
        bucket_minibatches=True,
    )


class NeuralCoMappingAgent(CsoAgent):
    """NeuralCoMapping for one robot: CSO's GNN actor on :func:`ncm_graph` (no entropy feature,
    every reachable frontier legal) and the CNN critic. ``act``, ``get_value`` and
    ``get_action_and_value`` are :class:`~.agents.CsoAgent`'s, over this distribution."""

    def __init__(self, config: NcmAgentConfig | None = None) -> None:
        config = config or default_agent()
        if not isinstance(config, NcmAgentConfig):
            raise ValueError(f"config must be an NcmAgentConfig, got {type(config).__name__}")
        super().__init__(config)

    def distribution(self, obs: Mapping[str, torch.Tensor]) -> MaskedCategorical:
        """``Pi(f | s)`` over the reachable frontier slots."""
        graph = ncm_graph(obs)
        return MaskedCategorical(self.actor(graph), graph.action_mask)


def load_neural_comapping(folder: str | Path) -> tuple[NeuralCoMappingAgent, dict]:
    """The agent of a NeuralCoMapping checkpoint folder (eval mode) and its ``config.json``."""
    return load_comparator(folder, KIND, NeuralCoMappingAgent, NcmAgentConfig)


class NeuralCoMappingPolicy(CheckpointPolicy):
    """The learned NeuralCoMapping global policy of a checkpoint.

    Args:
        checkpoint: checkpoint folder; default ``data/checkpoints/neural-comapping``.
        deterministic: take the most probable reachable frontier (True) or sample one.
        seed: seeds the sampling when ``deterministic`` is False.

    Raises: as :class:`~.checkpoint_policy.CheckpointPolicy`.
    """

    name = NAME

    label = "NeuralCoMapping"
    train_hint = TRAIN_HINT

    def default_folder(self) -> Path:
        return default_checkpoint()  # read at call time: tests point it elsewhere

    load = staticmethod(load_neural_comapping)

    def reset(self) -> None:
        self.generator = torch.Generator().manual_seed(self.seed or 0)

    def select(self, obs: dict, info: dict) -> int:
        graph_obs = {k: obs[k] for k in GRAPH_KEYS}
        if not bool(reachable_mask(graph_obs).any()):
            raise ValueError("no reachable frontier in the observation: the episode is over")
        return self.agent.act(graph_obs, self.deterministic, self.generator)


def make_neural_comapping_policy(
    seed: int | None = None,
    checkpoint: str | Path | None = None,
    deterministic: bool = True,
) -> NeuralCoMappingPolicy:
    """Registry factory: ``make_policy("neural-comapping", seed=..., checkpoint=...,
    deterministic=...)``."""
    return NeuralCoMappingPolicy(checkpoint=checkpoint, deterministic=deterministic, seed=seed)


# ----------------------------------------------------------------------------------------------
# Training


def _adapter(config: ComparatorTrainConfig, agent) -> CsoEpisodeAdapter:
    """CSO's episode view (the graph observation, a frontier row as the action)."""
    return CsoEpisodeAdapter(privileged=config.critic_input == "privileged")


CARD = Card(
    title="NeuralCoMapping (single robot), trained with PPO",
    paper='Ye et al., "Multi-Robot Active Mapping via Neural Bipartite Graph Matching", CVPR 2022',
    summary=(
        "The GNN actor over frontier and path (history) nodes with geodesic robot-frontier edges "
        "and the CNN critic, trained with NeuralCoMapping's PPO settings. Unlike CSO it has no "
        "frontier-entropy node feature (zeroed) and no valid-distance mask: every reachable "
        "frontier is a legal action. Differences from the paper are listed in "
        "`cso_tutorial/cso/neural_comapping.py`."
    ),
    load=(
        '`make_policy("neural-comapping", checkpoint=<this folder>)` loads it '
        "(`data/checkpoints/neural-comapping` is the default)."
    ),
)


#: How :func:`train_neural_comapping` trains: its network, adapter, card and defaults.
TRAINING = ComparatorTraining(
    module=__name__,
    function="train_neural_comapping",
    imports={
        "NcmAgentConfig": __name__,
        "ActorConfig": "cso_tutorial.cso.actor",
        "CriticConfig": "cso_tutorial.cso.critic",
        "PPOConfig": "cso_tutorial.cso.ppo",
    },
    kind=KIND,
    agent_cls=NeuralCoMappingAgent,
    agent_config_cls=NcmAgentConfig,
    default_agent=default_agent,
    default_ppo=default_ppo,
    adapter_fn=_adapter,
    card=CARD,
    defaults={},
)


def train_neural_comapping(
    episodes: int, seed: int, out: str | Path, workers: int = 1, **options
) -> Path:
    """Train NeuralCoMapping with PPO in the decision-level model (:mod:`~.comparators`); the
    arguments are :meth:`~.comparators.ComparatorTraining.train`'s.

    The episode settings are those of the CSO runs (curriculum, random starts, the ``"area"``
    reward with 0.01 per metre driven, the semi-MDP discount 0.998 per local step), so the
    comparison with CSO isolates the entropy feature and the mask; the network
    :func:`default_agent`, PPO :func:`default_ppo`. The checkpoint's default folder is
    ``data/checkpoints/neural-comapping``.
    """
    return TRAINING.train(episodes, seed, out, workers, **options)
