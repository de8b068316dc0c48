"""Behaviour-cloning warm start: fit the policy's mean action to a scripted expert.

A sparse-reward agent starts by driving at random and rarely sees the goal. A scripted expert
already reaches many goals, so before RL the study (``RunSpec(bc_episodes=N)``,
``study --bc-episodes N``) can:

1. roll the expert for ``N`` seeded episodes in the run's own training env
   (:func:`expert_demonstrations`), recording at every step the input the model would have
   seen there (the raw observation through the run's observation pipeline: options, frame
   stack; normalisation is applied by the caller, with statistics fitted on these inputs) and the
   expert's action;
2. fit the mean action of the SB3 policy to those actions by mean squared error for a few
   epochs with a fresh Adam optimiser (:func:`behaviour_clone`), then hand the model to RL.

The expert (``bc_expert``, :data:`EXPERTS`) is the :class:`~cso_tutorial.navigation.baseline.
GapFollower` (it sees what the policy sees), or the privileged :class:`~cso_tutorial.navigation.
baseline.GeodesicExpert`, which plans on the map the policy never sees: a teacher-student setup
(as in "Learning by Cheating", Chen et al. 2019). A student that only copies the expert's own
states drifts off them and meets states it never saw labelled, so with ``dagger_rounds = R`` the
study adds R rounds of DAgger (Ross, Gordon and Bagnell 2011): the student drives ``N`` new
seeded episodes, the expert labels every state it visits (``student=`` of
:func:`expert_demonstrations`), and the student is refitted on all the labels so far.

Only the mean is fitted (PPO/A2C: the Gaussian's mean; SAC: the tanh-squashed mean): the policy's
exploration noise and its value function or critics keep their initial values, so RL starts from
the follower's behaviour with the algorithm's usual exploration. The Adam state is discarded;
the algorithm's own optimiser is untouched.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .baseline import GapFollower, GeodesicExpert
from .observations import previous_action

#: The experts a warm start can imitate: the gap follower, or the privileged geodesic teacher.
EXPERTS = ("gap", "geodesic")

#: Mini-batch size and learning rate of the fit.
BC_BATCH = 256
BC_LEARNING_RATE = 1e-3


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """The gap follower's rollouts as a supervised data set.

    Attributes:
        inputs: ``(N, D)`` float32 model inputs, one per step (before normalisation).
        actions: ``(N, 2)`` float32 normalised actions the follower took there.
        episodes: Episodes rolled.
        successes: Episodes that reached the goal.
    """

    inputs: np.ndarray
    actions: np.ndarray
    episodes: int
    successes: int


def make_expert(name: str, env):
    """The expert ``name`` (:data:`EXPERTS`) for ``env`` (the geodesic one reads its map).

    Raises:
        ValueError: An unknown name.
    """
    if name not in EXPERTS:
        raise ValueError(f"bc_expert must be one of {EXPERTS}, got {name!r}")
    return GapFollower() if name == "gap" else GeodesicExpert(env)


def expert_demonstrations(
    make_env: Callable,
    pipeline,
    episodes: int,
    seed0: int,
    expert: str = "gap",
    student: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Demonstrations:
    """Roll ``episodes`` episodes (seeds ``seed0, seed0 + 1, ...``) and label every step with the
    expert's action.

    Args:
        make_env: Builds the raw env (the observation the expert reads).
        pipeline: A :class:`~cso_tutorial.navigation.policy.LoadedPolicy` of the model to train,
            without normalisation: its ``model_input`` gives the model's input for a raw
            observation; its ``last_action`` is set to the executed action after every step, so
            a previous-action entry shows what was done.
        episodes: Episodes to roll (>= 1).
        seed0: Seed of the first episode.
        expert: A name of :data:`EXPERTS`.
        student: None (the expert drives), or a function from a model input to the action the
            student takes there (DAgger: the student drives, the expert only labels; the
            expert still sees every state, so its own memory, the follower's turning side,
            follows the episode). ``successes`` then counts the student's.

    Raises:
        ValueError: ``episodes < 1`` or an unknown expert.
    """
    if int(episodes) < 1:
        raise ValueError(f"bc_episodes must be >= 1, got {episodes}")
    env = make_env()
    teacher = make_expert(expert, env)
    inputs, actions, successes = [], [], 0
    for k in range(int(episodes)):
        obs, _ = env.reset(seed=int(seed0) + k)
        teacher.reset()
        pipeline.reset()
        while True:
            label, _ = teacher.predict(obs)
            x = np.asarray(pipeline.model_input(obs), dtype=np.float32).ravel()
            inputs.append(x)
            actions.append(np.asarray(label, dtype=np.float32))
            action = label if student is None else student(x)
            obs, _, terminated, truncated, info = env.step(action)
            pipeline.last_action = previous_action(action)
            if terminated or truncated:
                successes += bool(info["success"])
                break
    env.close()
    return Demonstrations(np.stack(inputs), np.stack(actions), int(episodes), successes)


def gap_follower_demonstrations(
    make_env: Callable, pipeline, episodes: int, seed0: int
) -> Demonstrations:
    """:func:`expert_demonstrations` of the :class:`GapFollower`, which drives."""
    return expert_demonstrations(make_env, pipeline, episodes, seed0, expert="gap")


def _is_sac(model) -> bool:
    return hasattr(model, "actor") and hasattr(model, "critic")


def action_mean(model, obs):
    """The policy's deterministic action for a batch of model inputs, differentiable (torch):
    the Gaussian mean (PPO, A2C; the env clips it) or SAC's squashed mean."""
    if _is_sac(model):
        return model.actor(obs, deterministic=True)
    return model.policy.get_distribution(obs).mode()


def action_mse(model, inputs: np.ndarray, actions: np.ndarray, batch: int = 4096) -> float:
    """Mean squared error between :func:`action_mean` and ``actions`` over ``inputs``."""
    import torch

    total = 0.0
    with torch.no_grad():
        for i in range(0, len(inputs), batch):
            x = torch.as_tensor(inputs[i : i + batch], dtype=torch.float32, device=model.device)
            y = torch.as_tensor(actions[i : i + batch], dtype=torch.float32, device=model.device)
            total += float(((action_mean(model, x) - y) ** 2).sum())
    return total / (len(inputs) * actions.shape[1])


def behaviour_clone(
    model,
    inputs: np.ndarray,
    actions: np.ndarray,
    epochs: int = 10,
    seed: int = 0,
    batch_size: int = BC_BATCH,
    lr: float = BC_LEARNING_RATE,
) -> dict[str, float]:
    """Fit ``model``'s mean action to ``actions`` on ``inputs`` by MSE (see the module text).

    Args:
        model: An SB3 PPO, A2C or SAC model; changed in place.
        inputs: ``(N, D)`` model inputs, normalised as the model sees them.
        actions: ``(N, 2)`` target actions.
        epochs: Passes over the data (>= 1), shuffled by a torch generator seeded with ``seed``.
        seed: Seed of the shuffling.
        batch_size: Mini-batch size.
        lr: Adam learning rate.

    Returns:
        ``samples``, ``epochs``, ``mse_before`` and ``mse_after`` (:func:`action_mse` on the data).

    Raises:
        ValueError: ``epochs < 1`` or inputs and actions of different lengths.
    """
    import torch

    if int(epochs) < 1:
        raise ValueError(f"bc_epochs must be >= 1, got {epochs}")
    if len(inputs) != len(actions) or len(inputs) == 0:
        raise ValueError(f"need as many inputs as actions (> 0), got {len(inputs)}, {len(actions)}")
    before = action_mse(model, inputs, actions)
    params = model.actor.parameters() if _is_sac(model) else model.policy.parameters()
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(int(seed))
    x = torch.as_tensor(inputs, dtype=torch.float32, device=model.device)
    y = torch.as_tensor(actions, dtype=torch.float32, device=model.device)
    model.policy.set_training_mode(True)
    for _ in range(int(epochs)):
        order = torch.randperm(len(x), generator=gen)
        for i in range(0, len(x), batch_size):
            idx = order[i : i + batch_size]
            loss = ((action_mean(model, x[idx]) - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    model.policy.set_training_mode(False)
    after = action_mse(model, inputs, actions)
    return {"samples": len(x), "epochs": int(epochs), "mse_before": before, "mse_after": after}
