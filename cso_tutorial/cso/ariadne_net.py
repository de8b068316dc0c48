"""ARiADNE's network (:mod:`~.ariadne`): an adjacency-masked attention encoder over the
viewpoint graph (:mod:`~.ariadne_graph`), the pointer decoder over the robot's neighbour slots
(the actor), a value critic with its own encoder, and the agent that PPO trains.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from .ariadne_graph import FEATURES, OBS_KEYS, GraphConfig
from .comparators import check_int
from .masks import MaskedCategorical

#: ARiADNE's pointer logit clip ``C`` of ``C tanh(.)``.
POINTER_CLIP = 10.0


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


def action_mask(neighbor_mask: torch.Tensor) -> torch.Tensor:
    """``(B, k)`` legal slots of the robot's node (node 0): its neighbours, or slot 0 (stay)
    when it has none."""
    slots = neighbor_mask[:, 0].clone()
    has = slots[:, 1:].any(-1)
    slots[:, 0] = ~has
    return slots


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
