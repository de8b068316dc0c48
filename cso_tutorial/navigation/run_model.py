"""The SB3 model of a study run: built fresh, saved with its policy card (and SAC's replay
buffer), resumed from its checkpoint, and wrapped with its observation pipeline."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .algos import ALGO_CONFIGS
from .checkpoints import LinearDecay, load_model, load_replay_buffer, save_replay_buffer
from .policy import (
    NORMALISATION_SUFFIX,
    LoadedPolicy,
    ObsNormalisation,
    read_normalisation,
    save_policy,
)
from .run_envs import vec_normalize
from .run_spec import RunSpec


def run_learning_rate(spec: RunSpec) -> float | LinearDecay | None:
    """The run's learning rate: a float, a :class:`LinearDecay` for ``"linear:<start>"``, or None
    for SB3's default (the configuration's value, overridden by ``spec.extra``)."""
    lr = spec.algo_kwargs.get("learning_rate")
    if isinstance(lr, str) and lr.startswith("linear:"):
        return LinearDecay(float(lr.split(":", 1)[1]))
    return lr


def build_model(spec: RunSpec, env, device: str = "cpu"):
    """A fresh SB3 model of the run's configuration on ``env``."""
    import stable_baselines3 as sb3

    algo = ALGO_CONFIGS[spec.config][0]
    kwargs = spec.algo_kwargs
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = run_learning_rate(spec)
    return getattr(sb3, algo)("MlpPolicy", env, seed=spec.seed, device=device, verbose=0, **kwargs)


def run_policy(model, spec: RunSpec, venv, path: str | Path = "model.zip") -> LoadedPolicy:
    """The live ``model`` with the run's observation pipeline, acting on raw env observations
    as :func:`~cso_tutorial.navigation.policy.load_policy` of its saved zip would (the current
    ``VecNormalize`` statistics, copied)."""
    norm = vec_normalize(venv)
    stats = None if norm is None else ObsNormalisation.from_vec_normalize(norm)
    return LoadedPolicy(model, Path(path), spec.frame_stack, stats, observation=spec.observation)


def save_run_policy(model, path: Path, spec: RunSpec, venv) -> None:
    """Save ``model`` to ``path`` with its card and normalisation (:func:`save_policy`)."""
    save_policy(
        model,
        path,
        normalisation=vec_normalize(venv),
        frame_stack=spec.frame_stack,
        observation=spec.observation,
    )


#: SAC's replay buffer beside the checkpoint.
REPLAY_FILE = "replay_buffer.npz"


def save_checkpoint(model, path: Path, spec: RunSpec, venv) -> None:
    """:func:`save_run_policy`, plus the replay buffer (:data:`REPLAY_FILE`) of an off-policy
    run, so a resumed run keeps its experience."""
    save_run_policy(model, path, spec, venv)
    if spec.off_policy:
        save_replay_buffer(model, path.with_name(REPLAY_FILE))


def resume_model(spec: RunSpec, run_dir: Path, env, timesteps: int):
    """The checkpointed ``run_dir/model.zip`` on the training ``env``
    (:func:`~.run_envs.make_vec_env`), with the env's state restored: the ``VecNormalize``
    statistics (from the checkpoint's JSON file), SAC's replay buffer (:data:`REPLAY_FILE`, if
    present) and each env's step count ``timesteps // n_envs``, the clock of the shaping's
    annealing.

    Raises:
        FileNotFoundError: ``normalize`` is on but the checkpoint has no normalisation file.
    """
    norm = vec_normalize(env)
    if norm is not None:
        stats = read_normalisation(run_dir / ("model" + NORMALISATION_SUFFIX))
        norm.obs_rms.mean, norm.obs_rms.var = stats.mean.copy(), stats.var.copy()
        norm.obs_rms.count = stats.count
    kwargs: dict[str, Any] = {"learning_rate": run_learning_rate(spec)}
    if spec.off_policy:
        kwargs["train_freq"] = spec.algo_kwargs.get("train_freq", 1)
    model = load_model(run_dir / "model.zip", env=env, **kwargs)
    if spec.off_policy and (run_dir / REPLAY_FILE).exists():
        load_replay_buffer(model, run_dir / REPLAY_FILE)
    # the annealing clock: each env has made its share of the steps
    env.env_method("set_total_steps", int(timesteps) // spec.n_envs)
    return model
