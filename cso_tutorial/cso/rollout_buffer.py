"""What PPO learns from: observations as tensors, the rollout buffer, GAE and explained variance.

:class:`RolloutBuffer` keeps the transitions of whole episodes (or of a vector env's steps);
:func:`compute_gae` turns rewards, values and episode ends into advantages and returns (with a
per-transition discount for the semi-MDP); :mod:`.ppo` updates a policy on them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch

# ----------------------------------------------------------------------------------------------
# Observations as tensors


Obs = torch.Tensor | dict[str, torch.Tensor]


def obs_to_tensor(obs: np.ndarray | Mapping[str, np.ndarray], device="cpu") -> Obs:
    """A numpy observation (array or dict of arrays, batched) as torch tensors on ``device``."""
    if isinstance(obs, Mapping):
        return {k: torch.as_tensor(np.asarray(v), device=device) for k, v in obs.items()}
    return torch.as_tensor(np.asarray(obs), device=device)


def index_obs(obs: Obs, idx) -> Obs:
    """The samples ``idx`` of a batched observation (each array of a dict indexed alike)."""
    if isinstance(obs, dict):
        return {k: v[idx] for k, v in obs.items()}
    return obs[idx]


def stack_obs(obs_list: list[Obs]) -> Obs:
    """Observations of one shape stacked along a new first axis (a dict key by key)."""
    if isinstance(obs_list[0], dict):
        return {k: torch.stack([o[k] for o in obs_list]) for k in obs_list[0]}
    return torch.stack(obs_list)


def flatten_obs(obs: Obs) -> Obs:
    """(T, E, ...) -> (T * E, ...)."""
    if isinstance(obs, dict):
        return {k: v.reshape(-1, *v.shape[2:]) for k, v in obs.items()}
    return obs.reshape(-1, *obs.shape[2:])


# ----------------------------------------------------------------------------------------------
# Rollout storage


class RolloutBuffer:
    """Transitions of one rollout, appended step by step and stacked to ``(T, E, ...)`` tensors.

    ``dones[t, e]`` is 1 when env ``e``'s episode ended with the action of step ``t``
    (terminated or truncated; truncation is bootstrapped by adding ``gamma V(final obs)`` to that
    step's reward before it is stored). ``discounts[t, e]``, if given for every step, is that
    transition's own discount factor (semi-MDP); otherwise ``config.gamma`` applies.
    """

    def __init__(self) -> None:
        self.obs: list[Obs] = []
        self.actions: list[torch.Tensor] = []
        self.logprobs: list[torch.Tensor] = []
        self.rewards: list[torch.Tensor] = []
        self.dones: list[torch.Tensor] = []
        self.values: list[torch.Tensor] = []
        self.discounts: list[torch.Tensor | None] = []

    def __len__(self) -> int:
        return len(self.rewards)

    def add(self, obs: Obs, action, logprob, reward, done, value, discount=None) -> None:
        """Store one step for all envs: tensors with a leading ``E`` axis."""
        self.obs.append(obs)
        self.actions.append(torch.as_tensor(action))
        self.logprobs.append(torch.as_tensor(logprob, dtype=torch.float32))
        self.rewards.append(torch.as_tensor(reward, dtype=torch.float32))
        self.dones.append(torch.as_tensor(done, dtype=torch.float32))
        self.values.append(torch.as_tensor(value, dtype=torch.float32))
        self.discounts.append(
            None if discount is None else torch.as_tensor(discount, dtype=torch.float32)
        )

    def stacked(self) -> dict[str, Obs]:
        """All fields as ``(T, E, ...)`` tensors (``discounts`` only if every step has one)."""
        out = {
            "obs": stack_obs(self.obs),
            "actions": torch.stack(self.actions),
            "logprobs": torch.stack(self.logprobs),
            "rewards": torch.stack(self.rewards),
            "dones": torch.stack(self.dones),
            "values": torch.stack(self.values),
        }
        if self.discounts and all(d is not None for d in self.discounts):
            out["discounts"] = torch.stack(self.discounts)
        return out


# ----------------------------------------------------------------------------------------------
# Generalised Advantage Estimation


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float | torch.Tensor,
    gae_lambda: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns by GAE, as a visible reversed loop.

    Args:
        rewards: ``(T, E)`` rewards of each step.
        values: ``(T, E)`` ``V(s_t)`` of the observation each step acted on.
        dones: ``(T, E)`` 1 where the episode ended with step ``t`` (no bootstrap across it).
        next_value: ``(E,)`` ``V`` of the observation after the last step (ignored where
            ``dones[-1]`` is 1).
        gamma: discount factor, or ``(T, E)`` per-transition discount factors (semi-MDP).
        gae_lambda: GAE lambda.

    Returns:
        ``(advantages, returns)``, both ``(T, E)``; ``returns = advantages + values`` (the
        TD(lambda) targets of the value function).
    """
    num_steps = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    last_gae = torch.zeros_like(next_value, dtype=rewards.dtype)
    for t in reversed(range(num_steps)):
        next_v = next_value if t == num_steps - 1 else values[t + 1]
        not_done = 1.0 - dones[t]
        g = gamma[t] if isinstance(gamma, torch.Tensor) else gamma
        delta = rewards[t] + g * next_v * not_done - values[t]
        last_gae = delta + g * gae_lambda * not_done * last_gae
        advantages[t] = last_gae
    return advantages, advantages + values


def explained_variance(y_pred: torch.Tensor, y_true: torch.Tensor) -> float:
    """``1 - Var(y_true - y_pred) / Var(y_true)``; nan when ``y_true`` is constant."""
    var_y = torch.var(y_true)
    return float("nan") if var_y == 0 else float(1.0 - torch.var(y_true - y_pred) / var_y)
