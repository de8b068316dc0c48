"""The stages of a ``train-cso`` run before PPO: the cross-entropy search of the blend's weights
(:mod:`~.search`) and DAgger on the expert's labels (:mod:`~.dagger`).
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from ..exploration.scenes import Scene, scenes
from .checkpoint import save_checkpoint
from .episodes import validation_scenes
from .run_state import TrainRun, append_csv
from .train_config import TrainConfig

SEARCH_DIR, SEARCH_LOG = "search", "search_log.csv"
SEARCH_COLUMNS = ["generation", "mean_a", "mean_b", "std_a", "std_b", "best_model_steps"]
SEARCH_COLUMNS += ["mean_model_steps", "decisions", "val_steps_to_95", "kept", "seconds"]


def search_episodes(config: TrainConfig, generation: int) -> list[tuple[Scene, int]]:
    """The ``(scene, reset seed)`` training episodes of search generation ``generation``
    (1-based), shared by its candidates: a stream apart from every other stage's."""
    out = []
    for k in range(config.search_episodes):
        index = 4_000_000 + 10_000 * generation + k
        rng = np.random.default_rng([config.seed, index])
        pool = scenes("train")
        out.append((pool[int(rng.integers(len(pool)))], config.seed * 1_000_003 + index))
    return out


def search_stage(run: TrainRun, progress: bool) -> list[dict]:
    """The cross-entropy search of the blend's weights (:mod:`~.search`); leaves in
    ``run.agent`` the weights best on validation, those before the search included. Each
    generation is saved (``out/search/gen_<g>.json``) and reloaded by a restarted run."""
    config, agent = run.config, run.agent
    folder = run.out / SEARCH_DIR
    folder.mkdir(parents=True, exist_ok=True)
    mean = agent.actor.prior_weights.detach().numpy().astype(float).copy()
    start = mean.copy()
    std = np.full(2, config.search_std)
    t0 = time.perf_counter()
    rows = []
    for g in range(1, config.search_generations + 1):
        path = folder / f"gen_{g}.json"
        saved = saved_generation(path)
        if saved is None:
            mean, std, scores, record = search_generation(run, g, mean, std, path)
        else:
            mean, std, scores, record = saved
            t0 -= record.get("seconds", 0.0)  # its own time counts, not the reload's
        row = generation_row(g, mean, std, scores, record, time.perf_counter() - t0)
        rows.append(row)
        if progress:
            print(
                f"search generation {g}: weights ({mean[0]:.2f}, {mean[1]:.2f}), candidate "
                f"steps {scores.min():.0f} to {scores.max():.0f}, {row['seconds']:.0f} s",
                file=sys.stderr,
            )
    results, kept = keep_better_weights(run, start, mean)
    rows[-1].update(val_steps_to_95=results["searched"], kept=kept)
    rows.append(
        dict(
            generation=0,
            mean_a=float(start[0]),
            mean_b=float(start[1]),
            val_steps_to_95=results["start"],
            kept="start" if kept == "start" else "",
            seconds=time.perf_counter() - t0,
        )
    )
    for row in rows:
        append_csv(run.out / SEARCH_LOG, SEARCH_COLUMNS, row)
    return rows


def saved_generation(path: Path) -> tuple | None:
    """``(mean, std, scores, record)`` of a search generation saved at ``path``, or None."""
    if not path.exists():
        return None
    saved = json.loads(path.read_text())
    if "seconds" not in saved:
        warnings.warn(
            f"{path} has no 'seconds' (written before a generation recorded its time): "
            "the run's wall time leaves this generation's out",
            stacklevel=3,
        )
    return np.asarray(saved["mean"]), np.asarray(saved["std"]), np.asarray(saved["scores"]), saved


def search_generation(
    run: TrainRun, g: int, mean: np.ndarray, std: np.ndarray, path: Path
) -> tuple:
    """Run search generation ``g`` from ``(mean, std)`` (:func:`~.search.cem_generation`, every
    candidate scored on the generation's episodes) and save it at ``path``; returns ``(mean,
    std, scores, record)`` as :func:`saved_generation` does."""
    from .search import cem_generation, score_weights

    config, agent = run.config, run.agent
    rng = np.random.default_rng([config.seed, 5_000_000 + g])
    started = time.perf_counter()
    episodes = search_episodes(config, g)
    counted = []

    def score(c):
        steps, decisions = score_weights(agent, c, episodes, config.sensor, config.workers)
        counted.append(decisions)
        return steps

    new_mean, new_std, cands, scores = cem_generation(
        mean, std, rng, config.search_population, score
    )
    record = dict(
        mean=new_mean.tolist(),
        std=new_std.tolist(),
        candidates=cands.tolist(),
        scores=scores.tolist(),
        decisions=int(sum(counted)),
        seconds=time.perf_counter() - started,
    )
    path.write_text(json.dumps(record))
    return new_mean, new_std, scores, record


def generation_row(
    g: int, mean: np.ndarray, std: np.ndarray, scores: np.ndarray, record: dict, seconds: float
) -> dict:
    """The search log's row of generation ``g`` (before the validation)."""
    return dict(
        generation=g,
        mean_a=float(mean[0]),
        mean_b=float(mean[1]),
        std_a=float(std[0]),
        std_b=float(std[1]),
        best_model_steps=float(scores.min()),
        mean_model_steps=float(scores[0]),
        decisions=record["decisions"],
        val_steps_to_95="",
        kept="",
        seconds=seconds,
    )


def keep_better_weights(
    run: TrainRun, start: np.ndarray, searched: np.ndarray
) -> tuple[dict[str, float], str]:
    """Validate the blend's weights before (``start``) and after the search (``searched``)
    and leave the better in ``run.agent`` (the searched ones only if strictly better); returns
    the validation scores by name and the name kept."""
    from .dagger import validate_steps

    config, agent = run.config, run.agent
    val = validation_scenes(config.dagger_val_scenes)
    results = {}
    for name, weights in (("start", start), ("searched", searched)):
        with torch.no_grad():
            agent.actor.prior_weights.copy_(torch.as_tensor(weights, dtype=torch.float32))
        results[name], _ = validate_steps(agent, val, config.sensor, config.workers)
    kept = "searched" if results["searched"] < results["start"] else "start"
    with torch.no_grad():
        weights = searched if kept == "searched" else start
        agent.actor.prior_weights.copy_(torch.as_tensor(weights, dtype=torch.float32))
    return results, kept


#: The folder of the KL penalty's reference weights in a run.
REFERENCE = "reference"
#: The DAgger stage's folder in a run, and its log.
DAGGER_DIR, DAGGER_LOG = "dagger", "dagger_log.csv"
DAGGER_COLUMNS = [
    "round",
    "labels",
    "labels_total",
    "agreement",
    "bc_accuracy",
    "bc_loss",
    "val_steps_to_95",
    "best",
    "seconds",
]


def dagger_episode(config: TrainConfig, round_: int, k: int) -> tuple[Scene, int, int]:
    """``(scene, reset seed, sampling seed)`` of the ``k``-th labelled episode of DAgger round
    ``round_`` (1-based): a stream apart from the PPO and warm-start episodes."""
    index = 2_000_000 + 10_000 * round_ + k
    rng = np.random.default_rng([config.seed, index])
    pool = scenes("train")
    return pool[int(rng.integers(len(pool)))], config.seed * 1_000_003 + index, index


def dagger_stage(run: TrainRun, progress: bool) -> list[dict]:
    """DAgger rounds (:mod:`~.dagger`); leaves the best round's weights in ``run.agent``.

    Each round's labels and weights are saved under ``out/dagger/``; a run restarted in the
    same folder (same settings, checked) reloads the rounds it finds instead of redoing them.
    """
    from .dagger import validate_steps

    config, agent = run.config, run.agent
    folder = dagger_folder(run)
    val = validation_scenes(config.dagger_val_scenes)
    t0 = time.perf_counter()
    best_val, _ = validate_steps(agent, val, config.sensor, config.workers)
    best_state = {k: v.clone() for k, v in agent.state_dict().items()}
    rows = [
        dict(
            round=0,
            labels=0,
            labels_total=0,
            val_steps_to_95=best_val,
            best=True,
            seconds=time.perf_counter() - t0,
        )
    ]
    append_csv(run.out / DAGGER_LOG, DAGGER_COLUMNS, rows[0])
    data: list[dict] = []
    for r in range(1, config.dagger_rounds + 1):
        part = round_labels(run, r, folder / f"labels_{r}.pt")
        data.append(part)
        fit = round_fit(run, r, data, folder / f"round_{r}")
        score, _ = validate_steps(agent, val, config.sensor, config.workers)
        row = dict(
            round=r,
            labels=len(part["actions"]),
            labels_total=sum(len(p["actions"]) for p in data),
            agreement=float((part["driven"] == part["actions"]).float().mean()),
            bc_accuracy=fit.get("bc_accuracy", ""),
            bc_loss=fit.get("bc_loss", ""),
            val_steps_to_95=score,
            best=score < best_val,
            seconds=time.perf_counter() - t0,
        )
        if score < best_val:
            best_val, best_state = score, {k: v.clone() for k, v in agent.state_dict().items()}
        append_csv(run.out / DAGGER_LOG, DAGGER_COLUMNS, row)
        rows.append(row)
        if progress:
            print(
                f"DAgger round {r}: {row['labels']} labels ({row['labels_total']} in all), "
                f"validation steps to 95 % {score:.1f} (best {best_val:.1f}), "
                f"{row['seconds']:.0f} s",
                file=sys.stderr,
            )
    agent.load_state_dict(best_state)
    return rows


def dagger_folder(run: TrainRun) -> Path:
    """The run's DAgger folder, stamped with the run's settings (a folder stamped with others
    raises ValueError: its rounds are another run's)."""
    folder = run.out / DAGGER_DIR
    folder.mkdir(parents=True, exist_ok=True)
    stamp = folder / "config.json"
    settings = json.dumps(run.config.to_dict(), sort_keys=True)
    if stamp.exists() and stamp.read_text() != settings:
        raise ValueError(
            f"{folder} holds DAgger rounds of a run with other settings; remove it or use "
            "another --out"
        )
    stamp.write_text(settings)
    return folder


def round_labels(run: TrainRun, r: int, path: Path) -> dict:
    """The expert's labels of DAgger round ``r``: reloaded from ``path``, or collected on the
    round's episodes (:func:`~.dagger.label_episodes`) and saved there."""
    from .dagger import label_episodes, load_labels, save_labels

    if path.exists():
        return load_labels(path)
    config = run.config
    episodes = [dagger_episode(config, r, k) for k in range(config.dagger_episodes)]
    part = label_episodes(
        run.agent,
        config.dagger_expert,
        episodes,
        config.sensor,
        config.max_local_steps,
        config.dagger_beta,
        config.workers,
    )
    save_labels(path, part)
    return part


def round_fit(run: TrainRun, r: int, data: list[dict], weights: Path) -> dict:
    """Fit ``run.agent`` to every round's labels so far (:func:`~.imitation.behaviour_cloning`)
    and save the weights at ``weights``, or reload them from there; the fit's statistics (none
    when reloaded)."""
    from .checkpoint import load_agent
    from .imitation import behaviour_cloning, merge_demos

    agent = run.agent
    if (weights / "config.json").exists():
        fitted, _ = load_agent(weights)
        agent.load_state_dict(fitted.state_dict())
        return {}
    fit = behaviour_cloning(
        agent,
        merge_demos(*data),
        epochs=run.config.dagger_epochs,
        generator=torch.Generator().manual_seed(run.config.seed * 1_000_003 + r),
    )
    save_checkpoint(weights, agent, {"dagger_round": r})
    return fit


def stages_before_ppo(run: TrainRun, progress: bool) -> None:
    """The search and the DAgger stage of a new run, each when its config asks for it."""
    if run.config.search_generations:
        run.search_stats = search_stage(run, progress)
    if run.config.dagger_rounds:
        run.dagger_stats = dagger_stage(run, progress)
