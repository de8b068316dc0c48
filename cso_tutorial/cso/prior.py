"""A greedy prior inside the actor: the learned scores as a residual on Greedy-Info's order.

With ``ActorConfig.prior = "greedy-info"`` the actor's logits are

    logit_f = prior_scale * g_f + r_f,      g_f = -(rank of f in Greedy-Info's order)

over the valid frontier slots, where Greedy-Info's order is largest entropy first, then the
smallest geodesic distance, then the lowest row (its own tie rule), and ``r_f`` is the GNN's
score, whose last layer starts at zero. At initialisation the deterministic policy is therefore
exactly Greedy-Info and the stochastic one prefers its choice by ``exp(prior_scale)`` over the
next; training moves the residual where Greedy-Info's choice is worse. This is the residual-policy
idea (a learned correction on a fixed controller) with a ranking as the base policy; the CSO paper
trains its actor from scratch, so the prior is this course's option, off by default.

With ``prior = "greedy-mix"`` the base policy is a learned blend of both greedy orders,

    logit_f = a * g_f + b * d_f + r_f,      d_f = -(rank of f in Greedy-Dist's order)

with ``a`` (starting at ``prior_scale``) and ``b`` (starting at 0) two parameters of the actor
trained with the residual. Training still starts exactly at Greedy-Info, but the one direction
that matters most in the depth regime (how much nearness should outweigh entropy: Greedy-Dist
reaches 95 % coverage there in fewer steps than Greedy-Info) is a single weight, which a search
(:mod:`~.search`) or a gradient can move directly, where the GNN residual would have to learn it
from the edges.

The prior reads the observation only, as every policy but the oracle does: the entropy feature
of the frontier nodes (``nodes[:, f, 4]``, the entropy over the disc area, monotone in the
entropy Greedy-Info compares) and the robot node's row of ``edges`` (the geodesic robot-frontier
distance; the robot node is the path node whose ``history`` feature is 1).
"""

from __future__ import annotations

import torch

from ..exploration.observation import F_MAX, NODE_FEATURES

#: Priors :class:`~.actor.ActorConfig` accepts (None: no prior).
PRIORS = ("greedy-info", "greedy-mix")
ENTROPY = NODE_FEATURES.index("entropy")
HISTORY = NODE_FEATURES.index("history")


def _robot_distances(nodes: torch.Tensor, edges: torch.Tensor) -> torch.Tensor:
    """``(B, F_MAX)`` geodesic robot-frontier distances (the robot node's row of ``edges``)."""
    robot = F_MAX + nodes[:, F_MAX:, HISTORY].argmax(dim=1)
    return edges[torch.arange(nodes.shape[0]), robot, :F_MAX].float()


def _rank(keys: list[torch.Tensor], valid: torch.Tensor) -> torch.Tensor:
    """``-rank`` of the valid slots under the lexicographic order of ``keys`` (first key first,
    each minimised, then the lowest slot); ``-F_MAX`` on invalid slots."""
    b = valid.shape[0]
    order = torch.arange(F_MAX).expand(b, F_MAX)
    for key in reversed(keys):  # stable sorts, last key first
        key = torch.where(valid, key, torch.full_like(key, float("inf")))
        order = order.gather(1, torch.sort(key.gather(1, order), dim=1, stable=True).indices)
    rank = torch.empty_like(order)
    rank.scatter_(1, order, torch.arange(F_MAX).expand(b, F_MAX))
    return torch.where(valid, -rank.float(), torch.full(rank.shape, -float(F_MAX)))


def greedy_dist_rank(
    nodes: torch.Tensor, edges: torch.Tensor, action_mask: torch.Tensor
) -> torch.Tensor:
    """Greedy-Dist's preference over the frontier slots as logits, ``(B, F_MAX)`` float: the
    nearest first, then the largest entropy, then the lowest row (arguments and values as
    :func:`greedy_info_rank`)."""
    entropy = nodes[:, :F_MAX, ENTROPY].float()
    return _rank([_robot_distances(nodes, edges), -entropy], action_mask.bool())


def greedy_info_rank(
    nodes: torch.Tensor, edges: torch.Tensor, action_mask: torch.Tensor
) -> torch.Tensor:
    """Greedy-Info's preference over the frontier slots as logits, ``(B, F_MAX)`` float.

    Args:
        nodes: ``(B, N_MAX, len(NODE_FEATURES))`` node features.
        edges: ``(B, N_MAX, N_MAX)`` edge distances, metres.
        action_mask: ``(B, F_MAX)`` valid frontier slots.

    Returns:
        ``-rank``: 0 for Greedy-Info's choice, -1 for its second choice, ... over the valid
        slots; ``-F_MAX`` on invalid slots (the masked softmax drops them anyway).
    """
    entropy = nodes[:, :F_MAX, ENTROPY].float()
    return _rank([-entropy, _robot_distances(nodes, edges)], action_mask.bool())
