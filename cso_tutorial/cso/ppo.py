"""Proximal Policy Optimization from scratch, in one flat file (after CleanRL's ``ppo.py``).

PPO (Schulman et al. 2017, arXiv:1707.06347) maximises the clipped surrogate

  L_clip = E[ min(r_t A_t, clip(r_t, 1 - eps, 1 + eps) A_t) ],  r_t = pi(a_t|s_t) / pi_old(a_t|s_t)

with advantages ``A_t`` from Generalised Advantage Estimation (Schulman et al. 2016,
arXiv:1506.02438):

    delta_t = r_t + gamma V(s_{t+1}) (1 - done_t) - V(s_t)
    A_t     = delta_t + gamma lambda (1 - done_t) A_{t+1}

(``gamma`` may differ per transition: a semi-MDP whose actions last ``k_t`` time steps discounts
each by ``gamma_step ** k_t``, which is how CSO's variable-length global steps are trained).

The total loss is ``-L_clip + c_v * L_value - c_e * entropy``; the actor and the critic get
separate learning rates (CSO trains its critic at ``lr x 0.05``), gradients are clipped by norm
(globally, or per network). Everything here is generic: an *agent* is any ``nn.Module`` with

- ``actor`` and ``critic`` sub-modules (their parameters form the two optimiser groups),
- ``get_value(obs) -> (B,)`` and
- ``get_action_and_value(obs, action=None, generator=None) -> (action, log_prob, entropy, value)``,

where ``obs`` is a batched tensor or a dict of batched tensors (action masks travel inside the
observation). :class:`~.agents.MlpAgent` learns CartPole-v1 with it
(``benchmarks/ppo_vs_sb3.py``); :class:`~.agents.CsoAgent` learns exploration
(:mod:`~.train`). Logged metrics:

- ``approx_kl``: ``E[(r - 1) - log r]``, an unbiased, always-positive estimate of
  KL(pi_old || pi) (http://joschu.net/blog/kl-approx.html); a few 1e-2 is healthy.
- ``clipfrac``: fraction of samples whose ratio left ``[1 - eps, 1 + eps]``.
- ``explained_variance``: ``1 - Var(R - V) / Var(R)`` of the value predictions before the update;
  1 is perfect, 0 is no better than a constant, negative is worse.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from .rollout_buffer import (
    Obs,
    RolloutBuffer,
    compute_gae,
    explained_variance,
    flatten_obs,
    index_obs,
    obs_to_tensor,
)


@dataclass
class PPOConfig:
    """PPO hyperparameters (defaults: rl-baselines3-zoo's CartPole-v1 settings)."""

    total_steps: int = 100_000
    """total environment steps (all envs together)"""
    num_envs: int = 8
    """parallel environments in the vector env"""
    num_steps: int = 32
    """steps per environment per rollout (rollout size = num_envs x num_steps)"""
    learning_rate: float = 1e-3
    """Adam learning rate of the actor"""
    critic_lr_scale: float = 1.0
    """critic learning rate = learning_rate x this (CSO's published command: 0.05)"""
    anneal_lr: bool = True
    """decay both learning rates linearly to 0 over the run"""
    gamma: float = 0.98
    """discount factor"""
    gae_lambda: float = 0.8
    """GAE lambda: 0 = one-step TD, 1 = Monte Carlo"""
    num_minibatches: int = 1
    """minibatches per epoch"""
    update_epochs: int = 20
    """passes over each rollout"""
    norm_adv: bool = True
    """normalise advantages per minibatch"""
    clip_coef: float = 0.2
    """surrogate clipping epsilon"""
    anneal_clip: bool = True
    """decay clip_coef linearly to 0 over the run (as the zoo's lin_0.2)"""
    clip_vloss: bool = False
    """clip the value loss around the old values as well"""
    ent_coef: float = 0.0
    """entropy bonus coefficient"""
    vf_coef: float = 0.5
    """value loss coefficient"""
    max_grad_norm: float = 0.5
    """gradient-norm clip"""
    clip_grad_per_network: bool = False
    """clip the actor's and the critic's gradient norms separately (False: one global norm)"""
    target_kl: float | None = None
    """stop the epochs of an update early when approx_kl exceeds this (None: never)"""
    prior_lr_scale: float = 1.0
    """learning rate of the actor's prior weights (``greedy-mix``) = learning_rate x this"""
    kl_ref_coef: float = 0.0
    """weight of a penalty ``KL(pi || pi_ref)`` to a fixed reference policy (``ppo_update``'s
    ``reference``; 0: none), which keeps fine-tuning near a good starting policy"""
    bucket_minibatches: bool = False
    """form each epoch's minibatches from samples of similar size (the rollout's ``sizes``, e.g.
    a graph's node count) instead of at random: a batch of graphs is padded to its largest, so
    this cuts the padding work; samples tied in size are shuffled, and so is the order of the
    minibatches"""


# ----------------------------------------------------------------------------------------------
# The PPO update


def make_optimizer(agent: nn.Module, config: PPOConfig) -> torch.optim.Adam:
    """Adam with parameter groups: actor at ``lr``, critic at ``lr x critic_lr_scale`` and, if
    the actor has them (the ``greedy-mix`` prior), its prior weights at ``lr x
    prior_lr_scale``."""
    prior = getattr(agent.actor, "prior_weights", None)
    actor = [p for p in agent.actor.parameters() if p is not prior]
    groups = [{"params": actor, "lr": config.learning_rate, "name": "actor"}]
    groups.append(
        {
            "params": agent.critic.parameters(),
            "lr": config.learning_rate * config.critic_lr_scale,
            "name": "critic",
        }
    )
    if prior is not None:
        lr = config.learning_rate * config.prior_lr_scale
        groups.append({"params": [prior], "lr": lr, "name": "prior"})
    return torch.optim.Adam(groups, eps=1e-5)


def set_progress(optimizer: torch.optim.Optimizer, config: PPOConfig, frac_left: float) -> float:
    """Anneal the learning rates (if asked) to ``frac_left`` of their start; return the clip eps."""
    if config.anneal_lr:
        for group in optimizer.param_groups:
            scale = {"critic": config.critic_lr_scale, "prior": config.prior_lr_scale}.get(
                group.get("name"), 1.0
            )
            group["lr"] = frac_left * config.learning_rate * scale
    return config.clip_coef * (frac_left if config.anneal_clip else 1.0)


@dataclass
class FlatRollout:
    """A rollout flattened to ``(T * E, ...)`` samples, with its GAE advantages and returns."""

    obs: Obs
    actions: torch.Tensor
    logprobs: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor
    values: torch.Tensor

    @property
    def size(self) -> int:
        return self.returns.shape[0]


def flatten_rollout(
    rollout: dict[str, Obs], next_value: torch.Tensor, config: PPOConfig
) -> FlatRollout:
    """GAE over a stacked rollout (:func:`compute_gae`), every field flattened to samples."""
    advantages, returns = compute_gae(
        rollout["rewards"],
        rollout["values"],
        rollout["dones"],
        next_value,
        rollout.get("discounts", config.gamma),
        config.gae_lambda,
    )
    return FlatRollout(
        obs=flatten_obs(rollout["obs"]),
        actions=rollout["actions"].reshape(-1, *rollout["actions"].shape[2:]),
        logprobs=rollout["logprobs"].reshape(-1),
        advantages=advantages.reshape(-1),
        returns=returns.reshape(-1),
        values=rollout["values"].reshape(-1),
    )


def epoch_minibatches(
    batch_size: int,
    minibatch_size: int,
    sizes: torch.Tensor | None,
    generator: torch.Generator | None,
) -> list[torch.Tensor]:
    """One epoch's minibatches (sample indices): a random permutation cut in order or, with
    ``sizes``, the permutation stably sorted by size (ties stay shuffled), cut, and the chunks
    shuffled."""
    order = torch.randperm(batch_size, generator=generator)
    minibatches = [order[i : i + minibatch_size] for i in range(0, batch_size, minibatch_size)]
    if sizes is not None:
        by_size = order[torch.argsort(sizes.reshape(-1)[order], stable=True)]
        chunks = [by_size[i : i + minibatch_size] for i in range(0, batch_size, minibatch_size)]
        minibatches = [chunks[int(k)] for k in torch.randperm(len(chunks), generator=generator)]
    return minibatches


def ppo_update(
    agent: nn.Module,
    optimizer: torch.optim.Optimizer,
    rollout: dict[str, Obs],
    next_value: torch.Tensor,
    config: PPOConfig,
    clip_coef: float | None = None,
    generator: torch.Generator | None = None,
    reference: nn.Module | None = None,
    defer_critic: bool = False,
) -> dict[str, float] | tuple[dict[str, float], CriticUpdate]:
    """One PPO update on a stacked rollout (see :meth:`RolloutBuffer.stacked`).

    Args:
        agent: the agent (see the module docstring).
        optimizer: from :func:`make_optimizer`.
        rollout: ``(T, E, ...)`` tensors ``obs, actions, logprobs, rewards, dones, values``
            (and optionally ``discounts``, per-transition discount factors, and ``sizes``, what
            ``config.bucket_minibatches`` groups by).
        next_value: ``(E,)`` value of the observation after the rollout.
        config: hyperparameters.
        clip_coef: surrogate clip epsilon for this update (default ``config.clip_coef``).
        generator: torch generator for the minibatch shuffles.
        reference: a frozen agent with ``distribution(obs)``; with ``config.kl_ref_coef > 0``
            the loss adds ``kl_ref_coef * KL(pi || pi_ref)`` on each minibatch (its mean is
            reported as ``kl_ref``).
        defer_critic: run only the actor's side now and return the critic's as a
            :class:`CriticUpdate` to run later (``config.clip_grad_per_network`` only: then the
            two sides share nothing, see :class:`CriticUpdate`).

    Returns:
        Losses and diagnostics of the last epoch: ``policy_loss, value_loss, entropy, approx_kl,
        clipfrac, explained_variance, epochs``; with ``defer_critic`` the same without
        ``value_loss`` (its :meth:`CriticUpdate.run` returns it) and the :class:`CriticUpdate`.
    """
    if defer_critic and not config.clip_grad_per_network:
        raise ValueError("ppo_update(defer_critic=True) needs PPOConfig.clip_grad_per_network")
    clip_coef = config.clip_coef if clip_coef is None else clip_coef
    batch = flatten_rollout(rollout, next_value, config)
    minibatch_size = max(1, batch.size // config.num_minibatches)
    sizes = rollout.get("sizes") if config.bucket_minibatches else None
    # The frozen reference's logits do not change during the update: computed once, in
    # minibatch-sized chunks of similar graphs, instead of once per minibatch and epoch.
    with_ref = reference is not None and config.kl_ref_coef > 0
    ref_logits = reference_logits(reference, batch.obs, minibatch_size, sizes) if with_ref else None
    clipfracs: list[float] = []
    stats: dict[str, float] = {}
    epoch = 0
    done_minibatches: list[torch.Tensor] = []  # in the order they were used (for the critic)
    lrs = [group["lr"] for group in optimizer.param_groups]
    for epoch in range(1, config.update_epochs + 1):  # noqa: B007 (reported below)
        for mb in epoch_minibatches(batch.size, minibatch_size, sizes, generator):
            done_minibatches.append(mb)
            loss, terms, clipfrac = minibatch_loss(
                agent, batch, mb, config, clip_coef, ref_logits, defer_critic
            )
            clipfracs.append(clipfrac)
            step_optimizer(agent, optimizer, loss, config, defer_critic)
            stats = {name: term.item() for name, term in terms.items()}
        if config.target_kl is not None and stats["approx_kl"] > config.target_kl:
            break

    stats["clipfrac"] = float(np.mean(clipfracs))
    stats["explained_variance"] = explained_variance(batch.values, batch.returns)
    stats["epochs"] = float(epoch)
    if defer_critic:
        return stats, CriticUpdate(
            batch.obs, batch.values, batch.returns, done_minibatches, clip_coef, config, lrs
        )
    return stats


def minibatch_loss(
    agent: nn.Module,
    batch: FlatRollout,
    mb: torch.Tensor,
    config: PPOConfig,
    clip_coef: float,
    ref_logits: torch.Tensor | None,
    defer_critic: bool,
) -> tuple[torch.Tensor, dict[str, torch.Tensor], float]:
    """The PPO loss of minibatch ``mb``: clipped surrogate, entropy bonus, value loss (unless
    ``defer_critic``) and the KL penalty (with ``ref_logits``); returns the loss, its terms
    (``policy_loss, entropy, approx_kl[, value_loss][, kl_ref]``) and the clip fraction."""
    mb_obs = index_obs(batch.obs, mb)
    if ref_logits is not None or defer_critic:  # one actor pass: surrogate, entropy and penalty
        pi = agent.distribution(mb_obs)
        new_logprob, entropy = pi.log_prob(batch.actions[mb]), pi.entropy()
        new_value = None if defer_critic else agent.get_value(mb_obs)
    else:
        _, new_logprob, entropy, new_value = agent.get_action_and_value(mb_obs, batch.actions[mb])
    log_ratio = new_logprob - batch.logprobs[mb]
    ratio = log_ratio.exp()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean()
        clipfrac = float(((ratio - 1.0).abs() > clip_coef).float().mean())

    mb_adv = batch.advantages[mb]
    if config.norm_adv and len(mb) > 1:
        mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)

    # Clipped surrogate (as a loss to minimise: the max of the negated terms).
    pg_loss1 = -mb_adv * ratio
    pg_loss2 = -mb_adv * torch.clamp(ratio, 1 - clip_coef, 1 + clip_coef)
    pg_loss = torch.max(pg_loss1, pg_loss2).mean()

    entropy_loss = entropy.mean()
    loss = pg_loss - config.ent_coef * entropy_loss
    terms = {"policy_loss": pg_loss, "entropy": entropy_loss, "approx_kl": approx_kl}
    if not defer_critic:
        v_loss = _value_loss(new_value, batch.values[mb], batch.returns[mb], config, clip_coef)
        loss = loss + config.vf_coef * v_loss
        terms["value_loss"] = v_loss
    if ref_logits is not None:
        gap = (pi.logits - ref_logits[mb]).masked_fill(~pi.mask, 0.0)
        kl_ref = (pi.probs * gap).sum(-1).mean()
        loss = loss + config.kl_ref_coef * kl_ref
        terms["kl_ref"] = kl_ref
    return loss, terms, clipfrac


def step_optimizer(
    agent: nn.Module,
    optimizer: torch.optim.Optimizer,
    loss: torch.Tensor,
    config: PPOConfig,
    defer_critic: bool,
) -> None:
    """Backpropagate ``loss``, clip the gradient norms (per network or globally; the critic's
    not at all with ``defer_critic``) and step the optimiser."""
    optimizer.zero_grad()
    loss.backward()
    if config.clip_grad_per_network:  # a value-loss spike cannot shrink the policy step
        nn.utils.clip_grad_norm_(agent.actor.parameters(), config.max_grad_norm)
        if not defer_critic:
            nn.utils.clip_grad_norm_(agent.critic.parameters(), config.max_grad_norm)
    else:
        nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
    optimizer.step()


def _value_loss(
    new_value: torch.Tensor,
    old_value: torch.Tensor,
    returns: torch.Tensor,
    config: PPOConfig,
    clip_coef: float,
) -> torch.Tensor:
    """The value loss of a minibatch, optionally clipped around the rollout's values."""
    if config.clip_vloss:
        v_clipped = old_value + torch.clamp(new_value - old_value, -clip_coef, clip_coef)
        return 0.5 * torch.max((new_value - returns) ** 2, (v_clipped - returns) ** 2).mean()
    return 0.5 * ((new_value - returns) ** 2).mean()


@dataclass
class CriticUpdate:
    """The critic's side of a PPO update, to run after (or beside) the actor's.

    With gradients clipped per network the two sides of :func:`ppo_update` share nothing: the
    critic's gradients come from the value loss alone, the actor's from the surrogate, the
    entropy and the penalty, Adam keeps its moments per parameter, and the advantages were
    computed before the update. So the critic's epochs can run later, on the same minibatches in
    the same order at the learning rates of the update, and give the same weights (to rounding;
    exactly on the same number of threads) as the combined update. ``train-cso`` runs them in a
    rollout worker while the next episodes are collected (they only need the actor).
    """

    obs: Obs
    old_values: torch.Tensor
    returns: torch.Tensor
    minibatches: list[torch.Tensor]
    clip_coef: float
    config: PPOConfig
    lrs: list[float]
    """the optimiser groups' learning rates during the update"""

    def run(self, agent: nn.Module, optimizer: torch.optim.Optimizer) -> dict[str, float]:
        """Step the critic on every minibatch (only its parameters get gradients);
        ``{"value_loss"}`` of the last one."""
        current = [group["lr"] for group in optimizer.param_groups]
        for group, lr in zip(optimizer.param_groups, self.lrs, strict=True):
            group["lr"] = lr
        v_loss = torch.zeros(())
        try:
            for mb in self.minibatches:
                new_value = agent.get_value(index_obs(self.obs, mb))
                v_loss = _value_loss(
                    new_value, self.old_values[mb], self.returns[mb], self.config, self.clip_coef
                )
                optimizer.zero_grad()
                (self.config.vf_coef * v_loss).backward()
                nn.utils.clip_grad_norm_(agent.critic.parameters(), self.config.max_grad_norm)
                optimizer.step()
        finally:
            for group, lr in zip(optimizer.param_groups, current, strict=True):
                group["lr"] = lr
        return {"value_loss": v_loss.item()}


def reference_logits(
    reference: nn.Module, b_obs: Obs, chunk: int, sizes: torch.Tensor | None
) -> torch.Tensor:
    """The reference's normalised logits of every sample ``(B, A)``, without gradients, in
    chunks of ``chunk`` samples (grouped by ``sizes`` when given, so each pass pads little)."""
    n = len(next(iter(b_obs.values()))) if isinstance(b_obs, Mapping) else len(b_obs)
    order = torch.argsort(sizes.reshape(-1), stable=True) if sizes is not None else torch.arange(n)
    parts = []
    with torch.no_grad():
        for i in range(0, n, chunk):
            idx = order[i : i + chunk]
            parts.append((idx, reference.distribution(index_obs(b_obs, idx)).logits))
    out = parts[0][1].new_empty((n, *parts[0][1].shape[1:]))
    for idx, logits in parts:
        out[idx] = logits
    return out


# ----------------------------------------------------------------------------------------------
# Training loop on a gymnasium vector env


def train_vector_env(
    envs,
    agent: nn.Module,
    config: PPOConfig,
    seed: int = 0,
    log: Callable[[dict[str, float]], None] | None = None,
) -> list[dict[str, float]]:
    """Train ``agent`` with PPO on a gymnasium vector env (``autoreset_mode=SAME_STEP``).

    Args:
        envs: a ``gymnasium.vector.VectorEnv`` with ``config.num_envs`` copies, made with
            ``autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP`` (the final observation of
            an episode is in ``info["final_obs"]``, the returned observation is the next reset's).
        agent: the agent (see the module docstring).
        config: hyperparameters.
        seed: seeds the envs' resets, the action sampling and the minibatch shuffles.
        log: called with each update's row (global_step, episodes, mean_return, losses, ...).

    Returns:
        One row per finished episode: ``{"global_step", "return", "length"}``.
    """
    if envs.num_envs != config.num_envs:
        raise ValueError(f"envs has {envs.num_envs} copies, config.num_envs = {config.num_envs}")
    gen = torch.Generator().manual_seed(seed)
    optimizer = make_optimizer(agent, config)
    rollout_size = config.num_envs * config.num_steps
    num_updates = config.total_steps // rollout_size
    episodes: list[dict[str, float]] = []
    ep_return = np.zeros(config.num_envs)
    ep_length = np.zeros(config.num_envs, dtype=int)

    obs_np, _ = envs.reset(seed=seed)
    obs = obs_to_tensor(obs_np)
    global_step = 0
    t0 = time.perf_counter()
    for update in range(1, num_updates + 1):
        clip_coef = set_progress(optimizer, config, 1.0 - (update - 1) / num_updates)
        buffer = RolloutBuffer()
        for _ in range(config.num_steps):
            global_step += config.num_envs
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(obs, generator=gen)
            next_obs_np, raw_reward, terminated, truncated, info = envs.step(action.numpy())
            done = np.logical_or(terminated, truncated)
            ep_return += raw_reward
            ep_length += 1
            for e in np.flatnonzero(done):
                episodes.append(
                    {
                        "global_step": global_step,
                        "return": float(ep_return[e]),
                        "length": int(ep_length[e]),
                    }
                )
            ep_return[done], ep_length[done] = 0.0, 0
            # Truncation is not failure: bootstrap with the value of the final observation.
            reward = np.asarray(raw_reward, dtype=np.float64).copy()
            for e in np.flatnonzero(truncated & ~terminated):
                final = obs_to_tensor(_single(info["final_obs"][e]))
                with torch.no_grad():
                    reward[e] += config.gamma * float(agent.get_value(final)[0])
            buffer.add(obs, action, logprob, reward, done, value)
            obs = obs_to_tensor(next_obs_np)
        with torch.no_grad():
            next_value = agent.get_value(obs)
        stats = ppo_update(agent, optimizer, buffer.stacked(), next_value, config, clip_coef, gen)
        if log is not None:
            recent = [e["return"] for e in episodes[-20:]]
            log(
                {
                    "update": update,
                    "global_step": global_step,
                    "episodes": len(episodes),
                    "mean_return_20": float(np.mean(recent)) if recent else float("nan"),
                    "seconds": time.perf_counter() - t0,
                    **stats,
                }
            )
    return episodes


def _single(obs) -> np.ndarray | dict[str, np.ndarray]:
    """One env's observation with a batch axis of 1."""
    if isinstance(obs, Mapping):
        return {k: np.asarray(v)[None] for k, v in obs.items()}
    return np.asarray(obs)[None]
