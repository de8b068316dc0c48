"""The PPO stage of a ``train-cso`` run: collect episodes (in worker processes, the critic's
epochs beside the next episodes), update, validate and keep the best weights, checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..exploration.factory import shared_env
from ..exploration.scenes import Scene
from ..parallel import Executor
from ..world import SIZE_CATEGORIES
from .agents import CsoAgent
from .checkpoint import save_checkpoint
from .episodes import env_config, evaluate_policy, run_training_episode, scene_for_episode
from .ppo import (
    CriticUpdate,
    RolloutBuffer,
    ppo_update,
)
from .rollout import episode_generator, reset_seed, value_episode
from .run_state import EPISODE_COLUMNS, EPISODES_LOG, LATEST, TrainRun, append_csv
from .train_config import TrainConfig


def _validate(run: TrainRun, val_list: list[Scene]) -> float:
    """The validation score of the deterministic policy, higher is better: the mean coverage
    AUC, or minus the mean steps to 95 % (``val_metric``)."""
    run.agent.eval()
    if run.config.val_metric == "steps_to_95":
        from .dagger import validate_steps

        steps, _ = validate_steps(run.agent, val_list, run.config.sensor, run.config.workers)
        val = -steps
    else:
        val = float(
            np.mean(
                evaluate_policy(
                    run.agent, val_list, run.config.val_max_local_steps, run.config.sensor
                )
            )
        )
    run.agent.train()
    return val


def validate_initial(run: TrainRun, val_list: list[Scene]) -> None:
    """The untrained (or warm-started) weights are the first best: PPO must beat them."""
    run.best_val = run.initial_val = _validate(run, val_list)
    save_checkpoint(run.out, run.agent, {**run.extra(), "update": 0, "val_auc": run.best_val})


def _rollout_env(config: TrainConfig):
    """This worker's training env (:func:`~cso_tutorial.exploration.factory.shared_env`)."""
    cfg = env_config(
        config.max_local_steps, config.random_start, sensor=config.sensor, reward=config.reward
    )
    return shared_env(cfg, model=config.rollouts == "model")


def _training_episode(config: TrainConfig, agent: CsoAgent, env, episode: int):
    """Training episode ``episode`` into its own buffer: ``(buffer, episode row)``; not valued
    yet (:func:`value_episode`: the row's ``bootstrap``)."""
    scene = scene_for_episode(config, episode)
    plan = scene.floorplan()
    symmetry = 0
    if config.augment:
        symmetry = int(np.random.default_rng([config.seed, episode, 8]).integers(8))
        plan = plan.transformed(symmetry)
    buffer = RolloutBuffer()
    row = run_training_episode(
        env,
        agent,
        plan,
        reset_seed(config.seed, episode),
        buffer,
        episode_generator(config.seed, episode),
        config.ppo.gamma,
        config.reward_scale,
        config.gamma_per_local_step,
        privileged=config.critic_input == "privileged",
        value=False,
    )
    row.update(episode=episode, scene=scene.name, category=scene.category, symmetry=symmetry)
    return buffer, row


# What a forked pool worker inherits besides its job: the run and the critic's pending epochs
# (set just before the pool forks, cleared after; nothing of them is pickled).
_FORKED: dict = {}


@dataclass(frozen=True)
class EpisodeJob:
    """Training episode ``episode`` for a rollout worker: the agent rebuilt from its state."""

    config: TrainConfig
    agent_state: dict
    episode: int


@dataclass(frozen=True)
class CriticJob:
    """The pending critic epochs, on the run the forked worker inherited (:data:`_FORKED`)."""


def _pool_job(job: EpisodeJob | CriticJob):
    """A rollout worker's job: an episode (in the worker's env), or the critic's epochs
    (:func:`_run_critic`)."""
    torch.set_num_threads(1)
    if isinstance(job, CriticJob):
        return _run_critic(_FORKED["run"], _FORKED["critic"])
    agent = CsoAgent(job.config.agent)
    agent.load_state_dict(job.agent_state)
    return _training_episode(job.config, agent, _rollout_env(job.config), job.episode)


def _run_critic(run: TrainRun, critic: CriticUpdate) -> tuple[dict, list[dict], dict]:
    """Run ``critic``'s epochs on the run's agent and optimiser: ``(critic weights, the
    optimiser's state of each critic parameter, {"value_loss"})``."""
    stats = critic.run(run.agent, run.optimizer)
    states = [run.optimizer.state[p] for p in run.agent.critic.parameters()]
    return run.agent.critic.state_dict(), states, stats


def _merge_critic(run: TrainRun, result: tuple[dict, list[dict], dict]) -> dict:
    """Take a worker's :func:`_run_critic` result into the run; its statistics."""
    weights, states, stats = result
    run.agent.critic.load_state_dict(weights)
    for p, state in zip(run.agent.critic.parameters(), states, strict=True):
        run.optimizer.state[p] = state
    return stats


def collect_rollouts(
    run: TrainRun, env, update: int, bar, critic: CriticUpdate | None = None
) -> tuple[RolloutBuffer, list[dict], dict | None]:
    """The transitions of update ``update``'s episodes, valued, each logged to
    ``episodes.csv``, and the statistics of ``critic`` (the last update's pending critic
    epochs, only with ``workers > 1``; None: none).

    The episodes run in ``config.workers`` processes (the same transitions for any number, at
    one update thread); ``critic`` runs in one of them beside the episodes (they only need the
    actor), then the episodes are valued by the updated critic, as if it had run first.
    """
    config = run.config
    first = (update - 1) * config.episodes_per_update
    episodes = range(first, min(first + config.episodes_per_update, config.episodes))
    critic_stats = None
    if config.workers > 1 and len(episodes) + (critic is not None) > 1:
        state = {k: v.detach().clone() for k, v in run.agent.state_dict().items()}
        # Longest first (by scene size): a worker that gets a small scene last idles less while
        # the other finishes a large one. The results come back in episode order.
        rank = {c: k for k, c in enumerate(SIZE_CATEGORIES)}  # smallest first
        order = sorted(episodes, key=lambda e: -rank[scene_for_episode(config, e).category])
        jobs = [CriticJob()] if critic is not None else []
        jobs += [EpisodeJob(config, state, e) for e in order]
        _FORKED.update(run=run, critic=critic)
        try:
            out = Executor(workers=config.workers, start_method="fork").map(_pool_job, jobs)
        finally:
            _FORKED.clear()
        if critic is not None:
            critic_stats = _merge_critic(run, out.pop(0))
        done = dict(zip(order, out, strict=True))
        results = [done[e] for e in episodes]
    else:  # one worker: train() ran the critic's epochs right after the actor's
        results = [_training_episode(config, run.agent, env, e) for e in episodes]
    buffer = RolloutBuffer()
    rows = []
    torch.set_num_threads(config.update_threads)
    try:
        for part, row in results:
            value_episode(run.agent, part, 0, row.pop("bootstrap"))
            for name in ("obs", "actions", "logprobs", "rewards", "dones", "values", "discounts"):
                getattr(buffer, name).extend(getattr(part, name))
            row["update"] = update
            append_csv(run.out / EPISODES_LOG, EPISODE_COLUMNS, row)
            rows.append(row)
            bar.update(1)
    finally:
        torch.set_num_threads(1)
    return buffer, rows, critic_stats


def run_critic_here(run: TrainRun, critic: CriticUpdate) -> dict:
    """Run ``critic``'s epochs in this process, on ``config.update_threads`` threads."""
    torch.set_num_threads(run.config.update_threads)
    try:
        return critic.run(run.agent, run.optimizer)
    finally:
        torch.set_num_threads(1)


def update_policy(run: TrainRun, buffer: RolloutBuffer) -> tuple[dict, CriticUpdate | None]:
    """The actor's side of one PPO update on ``buffer`` and the critic's, still to run
    (:class:`~.ppo.CriticUpdate`); none for a single transition."""
    if len(buffer) <= 1:
        return {}, None
    torch.set_num_threads(run.config.update_threads)
    try:
        return _ppo_update(run, buffer)
    finally:
        torch.set_num_threads(1)


def _ppo_update(run: TrainRun, buffer: RolloutBuffer) -> tuple[dict, CriticUpdate]:
    rollout = buffer.stacked()
    rollout["sizes"] = rollout["obs"]["node_mask"].sum(-1)  # for ppo.bucket_minibatches
    return ppo_update(
        run.agent,
        run.optimizer,
        rollout,
        torch.zeros(1),
        run.config.ppo,
        generator=run.gen,
        reference=run.reference,
        defer_critic=True,
    )


def validate_and_keep_best(run: TrainRun, val_list: list[Scene], update: int) -> float:
    """Validate; save the weights as ``out/agent.pt`` if they beat the best so far."""
    val = _validate(run, val_list)
    if val > run.best_val:
        run.best_val = val
        save_checkpoint(run.out, run.agent, {**run.extra(), "update": update, "val_auc": val})
    return val


def save_latest(run: TrainRun) -> None:
    """Checkpoint the run in ``out/latest`` (what ``--resume`` continues from)."""
    save_checkpoint(
        run.out / LATEST,
        run.agent,
        {**run.extra(), "update": run.update},
        train_state={
            "optimizer": run.optimizer.state_dict(),
            "generator": run.gen.get_state(),
            "update": run.update,
            "best_val": run.best_val,
            "seconds": run.seconds,
            "val_auc_initial": run.initial_val,
            "bc": run.bc_stats,
            "train": run.config.to_dict(),
        },
    )
