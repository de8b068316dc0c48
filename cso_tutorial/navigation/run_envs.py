"""The envs of a study run: its keyword arguments per purpose (training, validation, test), one
gymnasium env behind the run's observation options, and the vectorised training envs."""

from __future__ import annotations

import math
from functools import partial
from typing import Any

from . import ENV_IDS
from .observations import NavObservation
from .run_spec import RunSpec


def env_options(spec: RunSpec, purpose: str = "train") -> dict[str, Any]:
    """Keyword arguments of the run's env for ``purpose``.

    ``"train"``: the training envs (reward mode, training split, episodes per layout, the
    shaping with the agent's discount; ``shaping_anneal_steps`` shared out over the envs, each
    counting its own steps). ``"validation"``, ``"test"``: evaluation envs, the reward mode and
    that split only (the paper's task, unshaped). Only the options that are on appear, so a run
    with all of them off builds its envs as before.
    """
    kwargs: dict[str, Any] = {"reward_mode": spec.reward}
    if spec.guide != "none":
        kwargs["guide"] = spec.guide
    split = spec.split(purpose)
    if split is not None:
        kwargs["layout_split"] = split
        if purpose == "train" and spec.episodes_per_layout > 1:
            kwargs["episodes_per_layout"] = spec.episodes_per_layout
    if purpose == "train" and spec.shaping_weight > 0:
        kwargs["shaping_weight"] = float(spec.shaping_weight)
        kwargs["shaping_gamma"] = spec.gamma if spec.shaping_gamma is None else spec.shaping_gamma
        if spec.shaping_anneal_steps is not None:
            kwargs["shaping_anneal_steps"] = math.ceil(spec.shaping_anneal_steps / spec.n_envs)
    return kwargs


def make_env(spec: RunSpec, purpose: str = "train", observe: bool = True, **env_kwargs):
    """A gymnasium env of the run for ``purpose`` (:func:`env_options`, updated by
    ``env_kwargs``), behind :class:`~cso_tutorial.navigation.observations.NavObservation` when
    ``observe`` and the run has observation options."""
    import gymnasium as gym

    env = gym.make(ENV_IDS[spec.env], **(env_options(spec, purpose) | env_kwargs))
    if observe and not spec.observation.identity:
        env = NavObservation(env, spec.observation)
    return env


def make_vec_env(spec: RunSpec):
    """``spec.n_envs`` Monitor-wrapped training envs in a ``DummyVecEnv`` (``env_workers=1``) or a
    :class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv` (more), seeded from
    ``spec.seed``; behind ``VecFrameStack`` (``frame_stack > 1``) and then ``VecNormalize``
    (``normalize``: observations only, statistics over the whole stack).

    The order puts ``VecNormalize`` outermost, where SB3's off-policy algorithms need it (they
    store its unnormalised observations, which must be the stacked ones, in the replay buffer).
    The reward is left as it is: it is already in [-1, 1] plus the shaping, and the runs compare
    on one scale.
    """
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

    from .vec import BatchedNavVecEnv, GroupedSubprocVecEnv

    grouped = spec.env_workers > 1
    if grouped:
        cls, kwargs = GroupedSubprocVecEnv, {"n_workers": spec.env_workers}
        if spec.batched_env:
            kwargs["batched"] = True
    else:
        cls, kwargs = (BatchedNavVecEnv if spec.batched_env else DummyVecEnv), None
    venv = sb3_make_vec_env(
        partial(make_env, spec),
        n_envs=spec.n_envs,
        seed=spec.seed,
        vec_env_cls=cls,
        vec_env_kwargs=kwargs,
        monitor_kwargs={"info_keywords": ("is_success",)},
    )
    if spec.frame_stack > 1:
        venv = VecFrameStack(venv, spec.frame_stack)
    if spec.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=spec.gamma)
    return venv


def vec_normalize(venv):
    """The ``VecNormalize`` in ``venv``'s wrappers, or None."""
    from stable_baselines3.common.vec_env import unwrap_vec_normalize

    return unwrap_vec_normalize(venv)


def base_envs(venv) -> list:
    """The unwrapped navigation envs of a ``DummyVecEnv`` (under any VecEnv wrappers); the envs of
    a :class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv` live in its workers: reach them
    with ``env_method``."""
    return [e.unwrapped for e in venv.unwrapped.envs]
