"""A learned comparator's training episodes: the env, each episode's scene and streams, and the
episodes of one PPO update, in this process or in ``workers`` processes with the same result.

Episode ``k`` explores the training scene :func:`~.episodes.scene_for_episode` (seed and index
alone pick it) in the decision-level model, with the critic's map channels on and the env's
``"area"`` reward; its scene, reset seed and sampling generator depend only on the run's seed and
``k`` (:func:`episode_setup`), so any number of workers gives the same transitions.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from ..exploration.env import ExplorationConfig, make_config
from ..exploration.factory import make_env, shared_env
from ..parallel import map_in_order
from .comparator_config import ComparatorTrainConfig
from .episodes import scene_for_episode
from .ppo import RolloutBuffer
from .rollout import EpisodeAdapter, episode_generator, reset_seed, run_episode


def env_config(config: ComparatorTrainConfig) -> ExplorationConfig:
    """The training env's config: the critic's map channels, the ``"area"`` reward and
    ``config.path_cost_per_m``."""
    return make_config(
        max_steps=config.max_local_steps,
        random_start=config.random_start,
        map_channels=True,
        sensor=config.sensor,
        reward="area",
        path_cost_per_m=config.path_cost_per_m,
    )


def make_rollout_env(config: ComparatorTrainConfig):
    """A new training env of ``config``: the decision-level model of :func:`env_config`."""
    return make_env(env_config(config), model=True)


def rollout_env(config: ComparatorTrainConfig):
    """This process's training env for ``config`` (built once, reused by later episodes)."""
    return shared_env(env_config(config), model=True)


def episode_setup(config: ComparatorTrainConfig, episode: int):
    """``(scene, plan, reset seed, sampling generator)`` of training episode ``episode``: the
    same streams as the CSO runs of :mod:`~.train`."""
    scene = scene_for_episode(config, episode)
    return (
        scene,
        scene.floorplan(),
        reset_seed(config.seed, episode),
        episode_generator(config.seed, episode),
    )


#: ``adapter_fn(config, agent) -> EpisodeAdapter``: what a comparator's agent sees in a training
#: episode and what its action means (:class:`~.rollout.EpisodeAdapter`).
AdapterFn = Callable[[ComparatorTrainConfig, nn.Module], EpisodeAdapter]


def training_episode(
    adapter_fn: AdapterFn, config: ComparatorTrainConfig, agent: nn.Module, env, episode: int
) -> tuple[RolloutBuffer, dict]:
    """Training episode ``episode`` (:func:`episode_setup`) in its own buffer: the semi-MDP
    episode of :func:`~.rollout.run_episode` with the comparator's adapter; ``(buffer, row)``."""
    scene, plan, seed, gen = episode_setup(config, episode)
    buffer = RolloutBuffer()
    row = run_episode(
        env,
        agent,
        adapter_fn(config, agent),
        plan,
        seed,
        buffer,
        gen,
        config.ppo.gamma,
        config.reward_scale,
        config.gamma_per_local_step,
    )
    row.update(episode=episode, scene=scene.name, category=scene.category)
    return buffer, row


def _episode_job(job: tuple) -> tuple[RolloutBuffer, dict]:
    """One training episode in a worker process: the agent rebuilt from its state."""
    adapter_fn, agent_cls, agent_config, state, config, episode = job
    torch.set_num_threads(1)
    agent = agent_cls(agent_config)
    agent.load_state_dict(state)
    return training_episode(adapter_fn, config, agent, rollout_env(config), episode)


def collect_episodes(
    adapter_fn: AdapterFn,
    agent: nn.Module,
    config: ComparatorTrainConfig,
    episodes: range,
) -> tuple[RolloutBuffer, list[dict]]:
    """The transitions of ``episodes`` in one buffer and their rows (``workers`` processes)."""
    if config.workers > 1 and len(episodes) > 1:
        state = {k: v.detach().clone() for k, v in agent.state_dict().items()}
        jobs = [(adapter_fn, type(agent), agent.config, state, config, e) for e in episodes]
        results = map_in_order(_episode_job, jobs, config.workers)
    else:
        env = rollout_env(config)
        results = [training_episode(adapter_fn, config, agent, env, e) for e in episodes]
    buffer = RolloutBuffer()
    rows = []
    for part, row in results:
        for name in ("obs", "actions", "logprobs", "rewards", "dones", "values", "discounts"):
            getattr(buffer, name).extend(getattr(part, name))
        rows.append(row)
    return buffer, rows
