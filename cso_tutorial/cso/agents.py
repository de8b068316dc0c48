"""Actor-critic agents with the interface :mod:`~.ppo` trains.

- :class:`MlpAgent`: two tanh MLPs (64, 64) for a Box observation and a Discrete action, the
  CleanRL/SB3 default; it trains CartPole-v1 in ``benchmarks/ppo_vs_sb3.py``.
- :class:`CsoAgent`: the CSO global policy, the GNN actor over the graph observation with the
  masked categorical over valid frontiers and the CNN critic over the 6-channel map.

Both expose ``actor``, ``critic``, ``get_value(obs)`` and
``get_action_and_value(obs, action=None, generator=None)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical

from .actor import ActorConfig, GraphActor
from .critic import CnnCritic, CriticConfig
from .graph import graph_from_obs
from .masks import MaskedCategorical
from .prior import greedy_dist_rank, greedy_info_rank


def _layer_init(layer: nn.Linear, std: float = 2**0.5, bias: float = 0.0) -> nn.Linear:
    """Orthogonal weights, constant bias (a PPO implementation detail of CleanRL and SB3)."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


class MlpAgent(nn.Module):
    """Separate actor and critic MLPs (64-64, tanh) for flat observations and discrete actions.

    Args:
        obs_dim: observation size.
        n_actions: number of discrete actions.
        hidden: hidden layer width.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: int = 64) -> None:
        super().__init__()
        self.critic = nn.Sequential(
            _layer_init(nn.Linear(obs_dim, hidden)),
            nn.Tanh(),
            _layer_init(nn.Linear(hidden, hidden)),
            nn.Tanh(),
            _layer_init(nn.Linear(hidden, 1), std=1.0),
        )
        self.actor = nn.Sequential(
            _layer_init(nn.Linear(obs_dim, hidden)),
            nn.Tanh(),
            _layer_init(nn.Linear(hidden, hidden)),
            nn.Tanh(),
            _layer_init(nn.Linear(hidden, n_actions), std=0.01),
        )

    def get_value(self, obs: torch.Tensor) -> torch.Tensor:
        """``V(s)``, shape ``(B,)``."""
        return self.critic(obs.float()).squeeze(-1)

    def get_action_and_value(
        self,
        obs: torch.Tensor,
        action: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample (or score the given) actions: ``(action, log_prob, entropy, value)``."""
        dist = Categorical(logits=self.actor(obs.float()))
        if action is None:
            action = torch.multinomial(dist.probs, 1, generator=generator).squeeze(-1)
        return action, dist.log_prob(action), dist.entropy(), self.get_value(obs)


@dataclass
class CsoAgentConfig:
    """Everything needed to rebuild a :class:`CsoAgent` (stored as the checkpoint's JSON)."""

    actor: ActorConfig = field(default_factory=ActorConfig)
    """GNN actor sizes"""
    critic: CriticConfig = field(default_factory=CriticConfig)
    """CNN critic sizes"""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["critic"]["widths"] = list(d["critic"]["widths"])
        d["critic"]["hidden"] = list(d["critic"]["hidden"])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> CsoAgentConfig:
        """Inverse of :meth:`to_dict`; unknown or missing fields raise ValueError."""
        try:
            actor = ActorConfig(**d["actor"])
            c = dict(d["critic"])
            c["widths"] = tuple(c["widths"])
            c["hidden"] = tuple(c["hidden"])
            critic = CriticConfig(**c)
        except (KeyError, TypeError) as err:
            raise ValueError(f"agent config needs 'actor' and 'critic' sections: {err}") from err
        return cls(actor=actor, critic=critic)


class CsoAgent(nn.Module):
    """The CSO global policy: GNN actor + CNN critic over the exploration observation.

    ``obs`` is a dict of batched tensors with the env's keys ``map, nodes, node_mask, edges,
    action_mask`` (see :mod:`~.graph`).
    """

    def __init__(self, config: CsoAgentConfig | None = None) -> None:
        super().__init__()
        self.config = config or CsoAgentConfig()
        self.actor = GraphActor(self.config.actor)
        self.critic = CnnCritic(self.config.critic)

    def distribution(self, obs: dict[str, torch.Tensor]) -> MaskedCategorical:
        """``Pi_mask(f | s)``: the masked categorical over frontier slots."""
        graph = graph_from_obs(obs)
        logits = self.actor(graph)
        actor = self.config.actor
        if actor.prior is not None:
            info = greedy_info_rank(graph.nodes, graph.edges, graph.action_mask).to(logits.dtype)
            if actor.prior == "greedy-info":
                logits = logits + actor.prior_scale * info
            else:  # greedy-mix: learned weights of both greedy orders
                dist = greedy_dist_rank(graph.nodes, graph.edges, graph.action_mask)
                w = self.actor.prior_weights
                logits = logits + w[0] * info + w[1] * dist.to(logits.dtype)
        return MaskedCategorical(logits, graph.action_mask)

    def get_value(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """``V(s)``, shape ``(B,)``."""
        return self.critic(obs["map"].float())

    def get_action_and_value(
        self,
        obs: dict[str, torch.Tensor],
        action: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample (or score the given) frontier slots: ``(action, log_prob, entropy, value)``."""
        dist = self.distribution(obs)
        if action is None:
            action = dist.sample(generator)
        return action, dist.log_prob(action), dist.entropy(), self.get_value(obs)

    @torch.no_grad()
    def act(
        self,
        obs: dict[str, np.ndarray],
        deterministic: bool = True,
        generator: torch.Generator | None = None,
    ) -> int:
        """The frontier slot for one (unbatched) numpy observation; the critic is not run."""
        dist = self.distribution({k: torch.as_tensor(np.asarray(v)) for k, v in obs.items()})
        return int(dist.mode()[0] if deterministic else dist.sample(generator)[0])
