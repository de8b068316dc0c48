"""Behaviour cloning of a heuristic global policy: a warm start for the CSO actor.

PPO from random weights learns slowly on a CPU budget of half an hour: every policy reaches
about 99 % coverage on the training scenes, so the signal is only *how fast*, and it is noisy.
An optional warm start (``TrainConfig.bc_policy``) first fits the actor to a teacher's choices
(e.g. Greedy-Info) on training scenes by maximising the masked log-likelihood of the teacher's
frontier,

    L_BC = - mean_t log Pi_mask(a_teacher_t | s_t),

then PPO improves on it. The teacher sees the same mask, so the target is always a valid
frontier. Only the graph part of the observation is stored (no critic map), so a few thousand
decisions fit in memory.

Cloning a teacher's own episodes teaches the states the teacher visits, not those the learner
will: :func:`collect_dagger` is one round of DAgger (Ross, Gordon and Bagnell, 2011): the learner
drives (or, with probability ``beta`` per decision, the expert), and the expert labels every
state visited; :func:`merge_demos` aggregates the rounds and :func:`behaviour_cloning` fits the
union. A privileged expert (the oracle, which reads the ground truth) is bound to the env first.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from .agents import CsoAgent

GRAPH_KEYS = ("nodes", "node_mask", "edges", "action_mask")


def collect_demonstrations(
    env, teacher, plans_and_seeds: list[tuple], on_episode: Callable[[], None] | None = None
) -> dict[str, torch.Tensor]:
    """Run ``teacher`` (a :class:`~cso_tutorial.exploration.policies.GlobalPolicy`) on each
    ``(plan, reset_seed)`` and record every decision: :func:`collect_dagger` with the expert
    driving every decision.

    Returns:
        ``{"nodes", "node_mask", "edges", "action_mask", "actions"}`` stacked over decisions.
    """
    demos = collect_dagger(env, None, teacher, plans_and_seeds, beta=1.0, on_episode=on_episode)
    del demos["driven"]
    return demos


def collect_dagger(
    env,
    agent: CsoAgent | None,
    expert,
    plans_and_seeds: list[tuple],
    beta: float = 0.0,
    generator: torch.Generator | None = None,
    deterministic: bool = False,
    on_episode: Callable[[], None] | None = None,
) -> dict[str, torch.Tensor]:
    """One DAgger round: on each ``(plan, reset_seed)``, ``agent`` drives (each decision, with
    probability ``beta``, the expert's choice is driven instead; with ``beta = 1`` always, and
    ``agent`` may be None) and ``expert`` (a
    :class:`~cso_tutorial.exploration.policies.GlobalPolicy`, bound to ``env`` when privileged)
    labels every visited state.

    Returns:
        The labelled states, as :func:`collect_demonstrations` returns them (``actions``: the
        expert's labels), plus ``driven``: the action taken at each state.
    """
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta!r}")
    if getattr(expert, "privileged", False):
        expert.bind(env)
    records: dict[str, list] = {k: [] for k in (*GRAPH_KEYS, "actions", "driven")}
    for plan, reset_seed in plans_and_seeds:
        obs, info = env.reset(seed=reset_seed, options={"plan": plan})
        expert.reset()
        while np.asarray(obs["action_mask"]).any():
            label = int(expert.select(obs, info))
            use_expert = beta >= 1.0 or (
                beta > 0.0 and float(torch.rand((), generator=generator)) < beta
            )
            graph = {k: obs[k] for k in GRAPH_KEYS}
            action = (
                label
                if use_expert
                else agent.act(graph, deterministic=deterministic, generator=generator)
            )
            for k in GRAPH_KEYS:
                records[k].append(np.asarray(obs[k]))
            records["actions"].append(label)
            records["driven"].append(action)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        if on_episode is not None:
            on_episode()
    return {k: torch.as_tensor(np.stack(v)) for k, v in records.items()}


def merge_demos(*parts: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The union of labelled datasets (DAgger's aggregation): every key the parts share,
    concatenated along the decisions."""
    if not parts:
        raise ValueError("merge_demos needs at least one dataset")
    keys = set.intersection(*(set(p) for p in parts))
    return {k: torch.cat([p[k] for p in parts]) for k in sorted(keys)}


def behaviour_cloning(
    agent: CsoAgent,
    demos: dict[str, torch.Tensor],
    epochs: int = 20,
    batch_size: int = 64,
    learning_rate: float = 1e-3,
    generator: torch.Generator | None = None,
) -> dict[str, float]:
    """Fit ``agent.actor`` to the teacher's actions (Adam on the masked cross-entropy).

    Returns:
        A dict of ``bc_loss`` (the last epoch's mean loss), ``bc_accuracy`` (the share of
        decisions where the actor's arg-max is the teacher's choice) and ``bc_decisions`` (the
        dataset size).
    """
    n = int(demos["actions"].shape[0])
    optimizer = torch.optim.Adam(agent.actor.parameters(), lr=learning_rate)
    loss_mean = float("nan")
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator)
        losses = []
        for start in range(0, n, batch_size):
            mb = order[start : start + batch_size]
            dist = agent.distribution({k: demos[k][mb] for k in GRAPH_KEYS})
            loss = -dist.log_prob(demos["actions"][mb]).mean()
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(agent.actor.parameters(), 1.0)
            optimizer.step()
            losses.append(loss.item())
        loss_mean = float(np.mean(losses))
    with torch.no_grad():
        hits = 0
        for start in range(0, n, 256):
            sl = slice(start, start + 256)
            mode = agent.distribution({k: demos[k][sl] for k in GRAPH_KEYS}).mode()
            hits += int((mode == demos["actions"][sl]).sum())
    return {"bc_loss": loss_mean, "bc_accuracy": hits / max(n, 1), "bc_decisions": n}
