"""CSO's training and validation episodes: which scene, which env, one episode, its score."""

from __future__ import annotations

import numpy as np
import torch

from ..exploration.config import DEFAULT_SENSOR
from ..exploration.env import ExplorationConfig, make_config
from ..exploration.factory import make_env
from ..exploration.scenes import Scene, scenes
from .agents import CsoAgent
from .ppo import (
    RolloutBuffer,
)
from .rollout import run_episode, tensor_obs
from .train_config import EARLY_CATEGORIES, EXPLORABLE_CHANNEL, TrainConfig


def scene_for_episode(config: TrainConfig, episode: int) -> Scene:
    """The training scene of episode ``episode`` (depends only on the seed and the index)."""
    rng = np.random.default_rng([config.seed, episode])
    early = episode < config.curriculum_fraction * config.episodes
    pool = scenes("train", EARLY_CATEGORIES if early else None)
    return pool[int(rng.integers(len(pool)))]


def bc_scene(config: TrainConfig, k: int) -> Scene:
    """The training scene of the ``k``-th teacher episode (a stream apart from the PPO episodes)."""
    rng = np.random.default_rng([config.seed, 1_000_000 + k])
    pool = scenes("train")
    return pool[int(rng.integers(len(pool)))]


def validation_scenes(n: int) -> list[Scene]:
    """The first ``n`` validation scenes, cycling through the categories (small, middle, ...)."""
    by_cat: dict[str, list[Scene]] = {}
    for s in scenes("val"):
        by_cat.setdefault(s.category, []).append(s)
    order = ["small", "middle", "large", "middle", "super-large", "large", "middle"]
    picked, used = [], {c: 0 for c in by_cat}
    while len(picked) < n:
        for c in order:
            if len(picked) < n and used[c] < len(by_cat[c]):
                picked.append(by_cat[c][used[c]])
                used[c] += 1
    return picked


def env_config(
    max_local_steps: int,
    random_start: bool,
    map_channels: bool = True,
    sensor: str = DEFAULT_SENSOR,
    reward: str = "area",
) -> ExplorationConfig:
    """The :class:`~cso_tutorial.exploration.env.ExplorationConfig` of CSO's training and
    validation envs (for :func:`~cso_tutorial.exploration.factory.make_env`)."""
    return make_config(
        max_steps=max_local_steps,
        random_start=random_start,
        map_channels=map_channels,
        sensor=sensor,
        reward=reward,
    )


class CsoEpisodeAdapter:
    """CSO's view of a training episode (:mod:`.rollout`): the env's graph observation and
    map, the action a frontier row. With ``privileged=False`` the stored maps have their
    ground-truth ``explorable`` channel zeroed (``TrainConfig.critic_input = "observed"``; only
    the critic reads the map). NeuralCoMapping's episodes are the same."""

    value_keys = ("map",)

    def __init__(self, privileged: bool = True) -> None:
        self.privileged = privileged

    def reset(self, obs: dict, info: dict) -> None:
        pass

    def observe(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        tobs = self.final_obs(obs, info)
        # The map's cells are 0 or 1: stored as bytes, a quarter of the memory and of what a
        # worker sends back (the critic reads it as float).
        tobs["map"] = tobs["map"].to(torch.uint8)
        return tobs

    def env_action(self, action: torch.Tensor, info: dict) -> int:
        return int(action[0])

    def final_obs(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        tobs = tensor_obs(obs)
        if not self.privileged:
            tobs["map"][:, EXPLORABLE_CHANNEL] = 0.0
        return tobs


def run_training_episode(
    env,
    agent: CsoAgent,
    plan,
    reset_seed: int,
    buffer: RolloutBuffer,
    gen: torch.Generator,
    gamma: float,
    reward_scale: float,
    gamma_per_local_step: float | None = None,
    privileged: bool = True,
    value: bool = True,
) -> dict:
    """Explore one scene with the sampling policy, appending transitions to ``buffer``: the
    semi-MDP episode of :func:`.rollout.run_episode` with :class:`CsoEpisodeAdapter` (its
    arguments and the row it returns are documented there)."""
    adapter = CsoEpisodeAdapter(privileged)
    return run_episode(
        env,
        agent,
        adapter,
        plan,
        reset_seed,
        buffer,
        gen,
        gamma,
        reward_scale,
        gamma_per_local_step,
        value=value,
    )


def evaluate_policy(
    agent: CsoAgent, scene_list: list[Scene], max_local_steps: int, sensor: str = DEFAULT_SENSOR
) -> list[float]:
    """Mean coverage over the local-step budget (the area under the coverage curve divided by the
    budget; after the episode ends its final coverage counts) of the deterministic policy on each
    scene, from the plan's start. It rewards both completeness and speed."""
    env = make_env(
        env_config(max_local_steps, random_start=False, map_channels=False, sensor=sensor)
    )
    out = []
    for scene in scene_list:
        obs, info = env.reset(seed=0, options={"plan": scene.floorplan()})
        curve = [info["coverage"]]
        while np.asarray(obs["action_mask"]).any():
            obs, _, terminated, truncated, info = env.step(agent.act(obs))
            curve.extend(info["local_curve"]["coverage"].tolist())
            if terminated or truncated:
                break
        curve = curve[: max_local_steps + 1]
        curve += [info["coverage"]] * (max_local_steps + 1 - len(curve))
        out.append(float(np.mean(curve)))
    return out
