"""The CSO actor: a graph neural network that scores every frontier node (the CSO paper, section 3).

Architecture (plain torch, no graph library):

1. Node encoder: MLP ``R^5 -> R^32`` on ``(x, y, semantic, history, I)``.
2. Edge encoder: MLP ``l_ij -> R^32`` on the distance ``l_ij`` (metres, divided by 10 and clipped
   at 100 m so the 1000 m "unreachable" sentinel stays a distinct but bounded input).
3. Three message-passing layers. Each is multi-head attention over the real nodes of the graph
   with the edge embedding in both the attention logits and the message:

       a_ij = softmax_j( q_i . k_j / sqrt(d) + w_h . e_ij )     (j over real nodes)
       m_i  = W_o [ sum_j a_ij v_j ,  mean_h sum_j a_ij e_ij ]
       h_i <- LayerNorm(h_i + m_i);   h_i <- LayerNorm(h_i + FFN(h_i))

4. Score head: MLP ``R^32 -> R`` on every frontier node, one logit per frontier action slot.

The masked softmax over valid frontiers (:class:`~.masks.MaskedCategorical`) turns the scores into
``Pi_mask(f | s)``. This follows NeuralCoMapping's attention GNN in spirit; the layer details are
this project's choice (the CSO main text is not public).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ..exploration.observation import NODE_FEATURES
from .graph import GraphBatch
from .prior import PRIORS

#: Distances are divided by this before the edge MLP, metres.
EDGE_SCALE_M = 10.0
#: Distances are clipped here before scaling, metres (the unreachable sentinel is 1000 m).
EDGE_CLIP_M = 100.0


@dataclass
class ActorConfig:
    """Sizes of the GNN actor."""

    node_features: int = len(NODE_FEATURES)
    """input features per node (x, y, semantic, history, entropy)"""
    hidden: int = 32
    """width of node and edge embeddings (the CSO paper: 32)"""
    layers: int = 3
    """message-passing layers (the CSO paper: 3)"""
    heads: int = 4
    """attention heads per layer (hidden must be divisible by it)"""
    prior: str | None = None
    """a base policy the scores are a residual on (:mod:`~.prior`): ``"greedy-info"``,
    ``"greedy-mix"`` (a learned blend of Greedy-Info's and Greedy-Dist's orders, starting at
    Greedy-Info), or None (the CSO paper's actor, scores alone)"""
    prior_scale: float = 2.0
    """logit step between consecutive ranks of the prior (only with ``prior``; with
    ``"greedy-mix"`` the starting weight of Greedy-Info's order)"""

    def __post_init__(self) -> None:
        if self.prior is not None and self.prior not in PRIORS:
            raise ValueError(
                f"ActorConfig.prior must be one of {', '.join(PRIORS)} or None, got {self.prior!r}"
            )
        if not self.prior_scale > 0:
            raise ValueError(f"ActorConfig.prior_scale must be > 0, got {self.prior_scale}")


def _mlp(n_in: int, n_hidden: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, n_hidden), nn.ReLU(), nn.Linear(n_hidden, n_out))


class MessagePassingLayer(nn.Module):
    """One attention message-passing layer with edge features (see the module docstring)."""

    def __init__(self, hidden: int, heads: int) -> None:
        super().__init__()
        if hidden % heads:
            raise ValueError(f"hidden ({hidden}) must be divisible by heads ({heads})")
        self.heads, self.d = heads, hidden // heads
        self.qkv = nn.Linear(hidden, 3 * hidden)
        self.edge_bias = nn.Linear(hidden, heads)
        self.out = nn.Linear(2 * hidden, hidden)
        self.norm1 = nn.LayerNorm(hidden)
        self.ffn = _mlp(hidden, 2 * hidden, hidden)
        self.norm2 = nn.LayerNorm(hidden)

    def forward(self, h: torch.Tensor, e: torch.Tensor, node_mask: torch.Tensor) -> torch.Tensor:
        """Update node embeddings.

        Args:
            h: ``(B, N, D)`` node embeddings.
            e: ``(B, N, N, D)`` edge embeddings.
            node_mask: ``(B, N)`` bool, True for real nodes (keys outside it get no attention).

        Returns:
            ``(B, N, D)`` new node embeddings.
        """
        b, n, dim = h.shape
        q, k, v = self.qkv(h).view(b, n, 3, self.heads, self.d).unbind(dim=2)  # (B, N, H, d)
        logits = torch.einsum("bihd,bjhd->bhij", q, k) / self.d**0.5
        logits = logits + self.edge_bias(e).permute(0, 3, 1, 2)  # (B, H, N, N)
        logits = logits.masked_fill(~node_mask[:, None, None, :], torch.finfo(h.dtype).min)
        attn = torch.softmax(logits, dim=-1)
        msg_v = torch.einsum("bhij,bjhd->bihd", attn, v).reshape(b, n, dim)
        msg_e = torch.einsum("bhij,bijc->bic", attn, e) / self.heads
        h = self.norm1(h + self.out(torch.cat([msg_v, msg_e], dim=-1)))
        return self.norm2(h + self.ffn(h))

    def edge_logit_weights(self, proj: nn.Linear) -> tuple[torch.Tensor, torch.Tensor]:
        """``(H, D)`` weights and ``(H,)`` biases of the logit bias ``w_h . e_ij`` as a function
        of the hidden edge features ``u`` when ``e = proj(u) = W u + c``: ``w_h W`` and
        ``w_h . c + b_h``."""
        return self.edge_bias.weight @ proj.weight, self.edge_bias.weight @ proj.bias + (
            self.edge_bias.bias
        )

    def forward_factored(
        self,
        h: torch.Tensor,
        u: torch.Tensor,
        edge_logits: torch.Tensor,
        proj: nn.Linear,
        node_mask: torch.Tensor,
    ) -> torch.Tensor:
        """:meth:`forward` on the edge embeddings ``e = proj(u)`` without forming them.

        Both places ``e`` enters are linear in it, so ``proj`` (the edge encoder's last layer,
        ``e = W u + c``) folds into them: the logit bias ``w_h . e_ij`` is linear in ``u``
        (:meth:`edge_logit_weights`; it does not depend on ``h``, so :class:`GraphActor`
        computes every layer's in one product) and, since each row of attention weights sums
        to 1, the edge message is ``mean_h sum_j a_ij e_ij = W (sum_j abar_ij u_ij) + c`` with
        ``abar`` the heads' mean. The same function of the same weights (equal to rounding),
        with no ``(B, N, N, D)`` matrix product.

        Args:
            h: ``(B, N, D)`` node embeddings.
            u: ``(B, N, N, D)`` hidden edge features (the edge encoder before ``proj``).
            edge_logits: ``(B, H, N, N)`` this layer's logit bias ``w_h . e_ij``.
            proj: the ``Linear(D, D)`` that maps ``u`` to the edge embeddings.
            node_mask: ``(B, N)`` bool, True for real nodes.
        """
        b, n, dim = h.shape
        q, k, v = self.qkv(h).view(b, n, 3, self.heads, self.d).unbind(dim=2)  # (B, N, H, d)
        logits = torch.einsum("bihd,bjhd->bhij", q, k) / self.d**0.5 + edge_logits
        logits = logits.masked_fill(~node_mask[:, None, None, :], torch.finfo(h.dtype).min)
        attn = torch.softmax(logits, dim=-1)
        msg_v = torch.einsum("bhij,bjhd->bihd", attn, v).reshape(b, n, dim)
        # A broadcast product and a sum: about twice as fast as the batched matrix product
        # here, forward and backward (its gradient for u is an outer product).
        msg_e = proj((attn.mean(dim=1)[..., None] * u).sum(dim=2))  # (B, N, D)
        h = self.norm1(h + self.out(torch.cat([msg_v, msg_e], dim=-1)))
        return self.norm2(h + self.ffn(h))


class GraphActor(nn.Module):
    """Scores frontier nodes of a :class:`~.graph.GraphBatch`: ``(B, F)`` logits."""

    def __init__(self, config: ActorConfig | None = None) -> None:
        super().__init__()
        self.config = config or ActorConfig()
        c = self.config
        self.node_encoder = _mlp(c.node_features, c.hidden, c.hidden)
        self.edge_encoder = _mlp(1, c.hidden, c.hidden)
        self.layers = nn.ModuleList(MessagePassingLayer(c.hidden, c.heads) for _ in range(c.layers))
        self.score = _mlp(c.hidden, c.hidden, 1)
        if c.prior is not None:  # the residual starts at zero: the policy starts at the prior
            nn.init.zeros_(self.score[-1].weight)
            nn.init.zeros_(self.score[-1].bias)
        if c.prior == "greedy-mix":  # weights of Greedy-Info's and Greedy-Dist's ranks
            self.prior_weights = nn.Parameter(torch.tensor([c.prior_scale, 0.0]))

    def forward(self, graph: GraphBatch) -> torch.Tensor:
        """Frontier scores ``(B, F)``; slots without a frontier node get 0 (mask them out)."""
        g = graph.compact()
        h = self.node_encoder(g.nodes)
        dist = g.edges.clamp(0.0, EDGE_CLIP_M) / EDGE_SCALE_M
        # The edge encoder's last layer is folded into each layer (forward_factored): the
        # (B, N, N, D) edge embeddings are never formed.
        proj = self.edge_encoder[2]
        u = self.edge_encoder[1](self.edge_encoder[0](dist.unsqueeze(-1)))  # (B, N, N, D)
        weights = [layer.edge_logit_weights(proj) for layer in self.layers]
        edge_logits = F.linear(
            u, torch.cat([w for w, _ in weights]), torch.cat([b for _, b in weights])
        ).permute(0, 3, 1, 2)  # (B, L * H, N, N): every layer's logit bias in one product
        heads = self.config.heads
        for k, layer in enumerate(self.layers):
            bias = edge_logits[:, k * heads : (k + 1) * heads]
            h = layer.forward_factored(h, u, bias, proj, g.node_mask)
        frontier_scores = self.score(h[:, g.frontier_col]).squeeze(-1)  # (B, K)
        scores = h.new_zeros(g.batch_size, g.num_actions)
        scores[:, g.frontier_slot] = frontier_scores
        return scores
