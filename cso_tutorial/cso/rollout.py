"""The semi-MDP training episode under every learned global policy, written once.

A global decision of the exploration env lasts ``k`` local steps (the FMM local policy drives to
the chosen frontier), so the episode is a semi-MDP: each transition is discounted by
``gamma_per_local_step ** k`` (at least one step), or by a constant ``gamma`` per decision. An
episode that runs out of its local-step budget before it is done is *truncated*, not ended: its
last reward gets the bootstrap ``discount * V(final state)``. The critic values the episode's
states in one batched pass at the end (the weights do not change within an episode, so the
values are the same as per step, for a quarter of the cost).

CSO, NeuralCoMapping, ANS and ARiADNE differ only in what the agent sees and what its action
means, which an :class:`EpisodeAdapter` says:

* :meth:`~EpisodeAdapter.observe`: the observation the agent acts on and the buffer stores;
* :meth:`~EpisodeAdapter.env_action`: the frontier row of the env that the sampled action names
  (CSO: the action is that row; ANS: a goal point, executed as the nearest reachable frontier;
  ARiADNE: a neighbouring viewpoint);
* :meth:`~EpisodeAdapter.final_obs`: the state after a truncated episode, for the bootstrap;
* :attr:`~EpisodeAdapter.value_keys`: the stored observation's entries the critic reads.

Each training episode ``k`` of a run with seed ``s`` resets its env with :func:`reset_seed` and
samples its actions from :func:`episode_generator`: both depend on ``s`` and ``k`` alone, so a
run's episodes do not depend on how many workers collect them.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from .ppo import Obs, RolloutBuffer


def reset_seed(seed: int, episode: int) -> int:
    """The env's reset seed of training episode ``episode`` of a run seeded ``seed``."""
    return seed * 1_000_003 + episode


def episode_generator(seed: int, episode: int) -> torch.Generator:
    """The action-sampling generator of training episode ``episode`` of a run seeded ``seed``."""
    return torch.Generator().manual_seed(seed * 1_000_003 + 3_000_000 + episode)


def tensor_obs(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """An env observation as a batch of one: each entry a tensor with a leading axis of 1."""
    return {k: torch.as_tensor(np.asarray(v))[None] for k, v in obs.items()}


def decision_discount(gamma: float, gamma_per_local_step: float | None, info: dict) -> float:
    """The discount of one decision: ``gamma``, or ``gamma_per_local_step ** k`` for a decision
    that lasted ``k`` local steps (``info["local_curve"]``; at least 1)."""
    if gamma_per_local_step is None:
        return gamma
    return gamma_per_local_step ** max(len(info["local_curve"]["step"]), 1)


class EpisodeAdapter(Protocol):
    """What one learned global policy sees and what its action means (see the module text)."""

    #: The entries of a stored observation that the critic reads.
    value_keys: tuple[str, ...]

    def reset(self, obs: dict, info: dict) -> None:
        """Start a new episode (after ``env.reset``)."""

    def observe(self, obs: dict, info: dict) -> Obs:
        """The batched observation the agent acts on, as the buffer stores it."""

    def env_action(self, action: torch.Tensor, info: dict) -> int:
        """The frontier row of the env that the sampled ``action`` names."""

    def final_obs(self, obs: dict, info: dict) -> Obs:
        """The observation of the state a truncated episode ended in (for its bootstrap)."""


def run_episode(
    env,
    agent,
    adapter: EpisodeAdapter,
    plan,
    seed: int,
    buffer: RolloutBuffer,
    gen: torch.Generator,
    gamma: float,
    reward_scale: float,
    gamma_per_local_step: float | None = None,
    value: bool = True,
) -> dict:
    """Explore ``plan`` with the sampling policy, appending the episode's transitions to
    ``buffer``.

    Args:
        env: The exploration env (or the decision-level model).
        agent: An agent with ``distribution(obs)`` and ``get_value(obs)``.
        adapter: What the agent sees and what its action means.
        plan: The floor plan to explore.
        seed: The env's reset seed.
        buffer: Where the transitions go.
        gen: The action-sampling generator.
        gamma: The discount per decision (without ``gamma_per_local_step``).
        reward_scale: Factor on the env's reward.
        gamma_per_local_step: With it, each transition stores its own discount
            (:func:`decision_discount`).
        value: Run the critic: value the episode's states and bootstrap a truncated episode
            now. With False the values stay 0 and the bootstrap is left to
            :func:`value_episode` (the row's ``bootstrap``).

    Returns:
        The episode row: ``return`` (the env's reward, unscaled), ``steps`` (decisions),
        ``local_steps``, ``coverage``; with ``value=False`` also ``bootstrap``: None, or for a
        truncated episode its last reward, discount and the critic's view of its final state.
    """
    obs, info = env.reset(seed=seed, options={"plan": plan})
    adapter.reset(obs, info)
    total, steps, first, bootstrap = 0.0, 0, len(buffer), None
    while np.asarray(obs["action_mask"]).any():
        tobs = adapter.observe(obs, info)
        action, logprob = sample_action(agent, tobs, gen)
        obs, reward, terminated, truncated, info = env.step(adapter.env_action(action, info))
        total += reward
        steps += 1
        r = reward * reward_scale
        discount = decision_discount(gamma, gamma_per_local_step, info)
        ended = terminated or truncated or not np.asarray(obs["action_mask"]).any()
        if truncated and not terminated:  # out of budget, not finished: bootstrap
            r, bootstrap = truncation_bootstrap(agent, adapter, obs, info, r, discount, value)
        per_step = gamma_per_local_step is not None
        store_transition(buffer, tobs, action, logprob, r, ended, discount if per_step else None)
        if ended:
            break
    row = {
        "return": total,
        "steps": steps,
        "local_steps": info["steps"],
        "coverage": info["coverage"],
    }
    if value:
        value_episode(agent, buffer, first, None, adapter.value_keys)
    else:
        row["bootstrap"] = bootstrap
    return row


def sample_action(agent, tobs: Obs, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """``(action, log_prob)`` sampled from the agent's policy, without gradients."""
    with torch.no_grad():
        dist = agent.distribution(tobs)
        action = dist.sample(gen)
        logprob = dist.log_prob(action)
    return action, logprob


def truncation_bootstrap(
    agent, adapter: EpisodeAdapter, obs, info, r: float, discount: float, value: bool
) -> tuple[float, tuple | None]:
    """The last reward ``r`` of a truncated episode and the deferred bootstrap: with ``value``
    ``(r + discount * V(final state), None)``, else ``(r, (r, discount, the critic's view of the
    final state))`` for :func:`value_episode`."""
    last = adapter.final_obs(obs, info)
    if value:
        with torch.no_grad():
            r += discount * float(agent.get_value(last)[0])
        return r, None
    return r, (r, discount, _critic_view(last, adapter.value_keys))


def store_transition(
    buffer: RolloutBuffer, tobs: Obs, action, logprob, r: float, ended: bool, discount
) -> None:
    """Append one decision (a batch of one) with value 0 (valued later, in one batch); its own
    ``discount`` when not None."""
    buffer.add(
        tobs,
        action,
        logprob,
        torch.tensor([r]),
        torch.tensor([float(ended)]),
        torch.zeros(1),
        None if discount is None else torch.tensor([discount]),
    )


def _critic_view(obs: Obs, keys: tuple[str, ...]) -> dict[str, torch.Tensor]:
    """The entries of ``obs`` the critic reads; a map as bytes (its cells are 0 or 1: exact, a
    quarter of what a worker sends back)."""
    return {k: obs[k].to(torch.uint8) if k == "map" else obs[k] for k in keys}


def value_episode(
    agent,
    buffer: RolloutBuffer,
    first: int,
    bootstrap: tuple | None,
    keys: tuple[str, ...] = ("map",),
) -> None:
    """Fill in the critic's values of the episode stored from ``buffer`` index ``first`` on (one
    batched pass over the stored observations' ``keys``) and, for a truncated episode, add
    ``discount * V(final state)`` to its last reward (``bootstrap``: ``(reward, discount, final
    observation)`` from :func:`run_episode` with ``value=False``, or None)."""
    if len(buffer) <= first:
        return
    with torch.no_grad():
        batch = {k: torch.cat([o[k] for o in buffer.obs[first:]]) for k in keys}
        values = agent.get_value(batch)
        buffer.values[first:] = list(values[:, None])
        if bootstrap is not None:  # the reward as run_episode would have stored it
            r, discount, last = bootstrap
            r += discount * float(agent.get_value(last)[0])
            buffer.rewards[-1] = torch.tensor([r], dtype=torch.float32)
