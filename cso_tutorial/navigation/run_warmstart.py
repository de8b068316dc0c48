"""The behaviour-cloning warm start of a study run, with its DAgger rounds
(:mod:`~cso_tutorial.navigation.warmstart` holds the demonstrations and the fit)."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .policy import LoadedPolicy, ObsNormalisation
from .run_envs import make_env, vec_normalize
from .run_spec import BC_SEED0, RunSpec


def warm_start(model, spec: RunSpec, env) -> dict[str, Any]:
    """Behaviour cloning of ``spec.bc_expert`` before RL (:mod:`~cso_tutorial.navigation.
    warmstart`), then ``spec.dagger_rounds`` rounds of DAgger.

    Round 0: the expert drives ``spec.bc_episodes`` episodes in the run's training env (seeds
    from :data:`~.run_spec.BC_SEED0`). Round ``r >= 1``: the deterministic student drives the next
    ``bc_episodes`` seeds and the expert labels its states. After each round the model is fitted
    on every label so far. With ``normalize`` the ``VecNormalize`` statistics are updated with each
    round's inputs first (as if they had been training observations), so the model is fitted on
    what it will see.

    Returns:
        The last fit's numbers (:func:`~cso_tutorial.navigation.warmstart.behaviour_clone`),
        ``episodes`` (of round 0), ``expert_success_rate`` (round 0), ``env_steps`` (of all
        rounds: the warm start's share of the run's experience) and ``rounds`` (per round: the
        driver, its success rate, the samples and the fit).
    """
    from .warmstart import behaviour_clone, expert_demonstrations

    pipeline = LoadedPolicy(
        model, Path("model.zip"), spec.frame_stack, None, observation=spec.observation
    )
    make = partial(make_env, spec, observe=False)
    norm = vec_normalize(env)
    inputs, actions, rounds, student = [], [], [], None
    for r in range(spec.dagger_rounds + 1):
        seed0 = BC_SEED0 + r * spec.bc_episodes
        demo = expert_demonstrations(
            make, pipeline, spec.bc_episodes, seed0, spec.bc_expert, student
        )
        inputs.append(demo.inputs)
        actions.append(demo.actions)
        stats = None
        if norm is not None:
            norm.obs_rms.update(demo.inputs.astype("float64"))
            stats = ObsNormalisation.from_vec_normalize(norm)
        x = np.concatenate(inputs)
        fit = behaviour_clone(
            model,
            x if stats is None else stats.apply(x),
            np.concatenate(actions),
            epochs=spec.bc_epochs,
            seed=spec.seed + r,
        )
        rate = demo.successes / demo.episodes
        driver = "expert" if student is None else "student"
        rounds.append({"round": r, "driver": driver, "success_rate": rate} | fit)
        student = partial(_student_action, model, stats)
    return fit | {
        "episodes": spec.bc_episodes,
        "expert_success_rate": rounds[0]["success_rate"],
        "env_steps": int(sum(len(x) for x in inputs)),
        "rounds": rounds,
    }


def _student_action(model, stats: ObsNormalisation | None, x: np.ndarray) -> np.ndarray:
    """The model's deterministic action for the un-normalised model input ``x``."""
    x = x if stats is None else stats.apply(x)
    action, _ = model.predict(x.reshape(model.observation_space.shape), deterministic=True)
    return action
