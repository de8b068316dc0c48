"""Evaluating a study run's policy: the test episodes, the validation that keeps the best
checkpoint during training, and the choice of the checkpoint on validation after it.

Every score here is on fixed seeded episodes: the test seeds from :data:`~.run_spec.EVAL_SEED0`,
the validation seeds from :data:`~.run_spec.VALID_SEED0` (disjoint from them).
"""

from __future__ import annotations

import csv
import tempfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_open
from . import ENV_IDS
from .evaluate import evaluate, results_table, summarise
from .guide import check_guide
from .policy import load_policy
from .run_model import run_policy, save_run_policy
from .run_spec import EVAL_SEED0, VALID_SEED0, RunSpec


def evaluate_model(
    model,
    env_kind: str,
    episodes: int,
    reward: str = "sparse",
    layout_seed: int = 0,
    seed0: int = EVAL_SEED0,
    deterministic: bool = True,
    layout_split: str | None = None,
    guide: str = "none",
) -> tuple[dict, list]:
    """Evaluation on ``episodes`` fixed seeds (``seed0``, ``seed0 + 1``, ...).

    ``model`` is anything with an SB3-style ``predict``: an SB3 model fed the raw observation,
    or a :class:`~cso_tutorial.navigation.policy.LoadedPolicy` (:func:`~.run_model.run_policy`,
    :func:`~cso_tutorial.navigation.policy.load_policy`) for a model trained with observation
    options. ``deterministic=True`` drives the Gaussian policy's mean action; ``False`` samples
    actions as in training, with torch's generator seeded per episode (see
    :func:`~cso_tutorial.navigation.evaluate.run_episode`). ``layout_seed`` other than 0
    evaluates on held-out hospital layouts, ``layout_split`` on a procedural split (complex env
    only, one or the other); ``guide="map"`` gives the complex env the map guide (a model
    trained with it observes the waypoint, not the goal). Returns
    :func:`~cso_tutorial.navigation.evaluate.summarise`'s dict and the episodes.
    """
    import gymnasium as gym

    kwargs: dict[str, Any] = {"reward_mode": reward}
    if env_kind == "complex":
        kwargs["layout_seed"] = layout_seed
        if layout_split is not None:
            kwargs["layout_split"] = layout_split
        if check_guide(guide) != "none":
            kwargs["guide"] = guide
    env = gym.make(ENV_IDS[env_kind], **kwargs)
    results = evaluate(env, model, range(seed0, seed0 + episodes), deterministic)
    env.close()
    return summarise(results), results


def evaluate_all(policy, spec: RunSpec, report: dict, prefix: str) -> tuple[dict, list]:
    """Fill ``report[prefix + "eval..."]``: deterministic and stochastic, on the training layouts
    (the test split for procedural layouts) and, for the complex env, on the held-out fixed pool.
    Returns the deterministic summary and episodes."""
    split = spec.split("test")
    guide = spec.guide
    summary, results = evaluate_model(
        policy, spec.env, spec.eval_episodes, spec.reward, layout_split=split, guide=guide
    )
    report[f"{prefix}eval"] = summary
    report[f"{prefix}eval_stochastic"], _ = evaluate_model(
        policy,
        spec.env,
        spec.eval_episodes,
        spec.reward,
        deterministic=False,
        layout_split=split,
        guide=guide,
    )
    if spec.env == "complex":
        for mode, det in (("", True), ("_stochastic", False)):
            report[f"{prefix}eval_heldout_layouts{mode}"], _ = evaluate_model(
                policy,
                spec.env,
                spec.eval_episodes,
                spec.reward,
                layout_seed=1000,
                deterministic=det,
                guide=guide,
            )
    return summary, results


def validate_model(model, spec: RunSpec) -> float:
    """Success rate of ``model`` on the validation episodes (sampled actions; the validation
    split for procedural layouts).

    With env workers (:class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv`), which wait
    while the model validates, the episodes are split among them (:func:`validation_part`): the
    same episodes, each seeded as in one process, and the training process's torch generator
    left where the last episode leaves it, as if it had driven them all itself.
    """
    import torch

    from .vec import GroupedSubprocVecEnv, split_evenly

    workers = model.get_env().unwrapped
    if not isinstance(workers, GroupedSubprocVecEnv) or len(workers.remotes) < 2:
        return validation_part(model, spec, range(spec.select_episodes))[0]
    parts = split_evenly(spec.select_episodes, len(workers.remotes))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "validating.zip"
        save_run_policy(model, path, spec=spec, venv=model.get_env())
        done = workers.run_in_workers(
            validation_part, [(str(path), asdict(spec), part) for part in parts]
        )
    torch.set_rng_state(done[-1][1])  # after the last episode, as in one process
    return float(np.mean([s for _, _, successes in done for s in successes]))


def validation_part(model, spec, episodes: range) -> tuple[float, Any, list[bool]]:
    """Validation episodes ``episodes`` (offsets from ``VALID_SEED0``) of ``model`` (or the
    path of its saved policy, with ``spec`` as a dict, in an env worker): their success rate,
    torch's generator state after the last, and each one's success."""
    import torch

    if isinstance(model, str):  # in a worker: the saved policy, one torch thread
        torch.set_num_threads(1)
        spec, policy = RunSpec.from_json(spec), load_policy(model)
    else:
        policy = run_policy(model, spec, model.get_env())
    summary, results = evaluate_model(
        policy,
        spec.env,
        len(episodes),
        spec.reward,
        seed0=VALID_SEED0 + episodes.start,
        deterministic=False,
        layout_split=spec.split("validation"),
        guide=spec.guide,
    )
    return summary["success_rate"], torch.get_rng_state(), [r.success for r in results]


def select_on_validation(
    candidates: dict[str, Any], spec: RunSpec, episodes: int | None = None
) -> dict[str, Any]:
    """The protocol's choice of a run's checkpoint, on validation episodes only.

    Each candidate (``{"model.zip": policy, "best_model.zip": policy}``) drives ``episodes``
    (default ``spec.select_episodes``) seeded validation episodes (seeds from ``VALID_SEED0``,
    the validation split for procedural layouts) with its deterministic policy, the headline
    mode; the highest success rate is
    chosen, the final model on a tie. A single candidate is scored too: the rate of the chosen
    checkpoint is what :func:`~.ship.ship_best_model` compares runs by. The test episodes play no
    part: they score the chosen checkpoint once.

    Returns:
        ``{"chosen": <zip name>, "episodes": N, "validation_success": {<zip name>: rate}}``.
    """
    if list(candidates)[:1] != ["model.zip"]:
        raise ValueError(f"candidates must start with 'model.zip', got {list(candidates)}")
    episodes = spec.select_episodes if episodes is None else int(episodes)
    rates = {}
    for name, policy in candidates.items():
        summary, _ = evaluate_model(
            policy,
            spec.env,
            episodes,
            spec.reward,
            seed0=VALID_SEED0,
            deterministic=True,
            layout_split=spec.split("validation"),
            guide=spec.guide,
        )
        rates[name] = summary["success_rate"]
    chosen = max(rates, key=lambda k: (rates[k], k == "model.zip"))
    return {"chosen": chosen, "episodes": episodes, "validation_success": rates}


def write_episodes(path: Path, results: list) -> None:
    """Per-episode results as a CSV table (:func:`~.evaluate.results_table`), atomically."""
    with atomic_open(path, "w", newline="") as fh:
        rows = results_table(results)
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
