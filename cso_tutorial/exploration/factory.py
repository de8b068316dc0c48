"""The exploration envs that training runs in, built from one :class:`~.env.ExplorationConfig`.

:func:`make_env` builds an :class:`~.env.ExplorationEnv` from a config (or, with
``model=True``, a :class:`~.decision_model.ModelRolloutEnv` whose episodes run in the
decision-level model after the env's first scan). :func:`shared_env` is the same env built once
per process and reused by every later episode with the same config: a training worker resets it
with each episode's plan, so nothing of one episode leaks into the next. Every trainer (CSO and
its stages, the learned comparators) gets its envs here.
"""

from __future__ import annotations

from .env import ExplorationConfig, ExplorationEnv

#: This process's shared envs, by (config, model, category).
_SHARED: dict[tuple[ExplorationConfig, bool, str], object] = {}


def make_env(config: ExplorationConfig, model: bool = False, category: str = "small"):
    """A new env of ``config`` (the decision-level model's with ``model``); ``category`` is
    the generator category of the plan it holds until the first ``reset`` with a plan."""
    env = ExplorationEnv(plan=None, category=category, config=config)
    if model:
        from .decision_model import ModelRolloutEnv

        return ModelRolloutEnv(env)
    return env


def shared_env(config: ExplorationConfig, model: bool = False, category: str = "small"):
    """This process's env of ``config`` (:func:`make_env`), built on first use."""
    key = (config, model, category)
    if key not in _SHARED:
        _SHARED[key] = make_env(config, model, category)
    return _SHARED[key]
