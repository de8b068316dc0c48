"""A learned comparator's training run (:func:`train_comparator`): PPO updates on whole
episodes, from seeded random weights, into a fresh folder.

``episodes_per_update`` whole episodes (:func:`~.comparator_episodes.collect_episodes`) feed one
:func:`~.ppo.ppo_update`. The run ends with the final weights saved in ``out``
(:func:`~.comparator_checkpoint.save_comparator`), ``train_log.csv`` (one row per update,
:data:`TRAIN_COLUMNS`), ``episodes.csv`` (one row per episode, :data:`EPISODE_COLUMNS`) and the
card (:func:`~.comparator_card.write_card`) with the exact command that made it. There is no
validation and no resume.
"""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..files import atomic_open, check_output_dir
from .checkpoint import CONFIG_FILE
from .comparator_card import Card, write_card
from .comparator_checkpoint import save_comparator
from .comparator_config import ComparatorTrainConfig
from .comparator_episodes import AdapterFn, collect_episodes
from .ppo import PPOConfig, RolloutBuffer, make_optimizer, ppo_update, set_progress

#: The two logs of a comparator run.
TRAIN_LOG, EPISODES_LOG = "train_log.csv", "episodes.csv"
TRAIN_COLUMNS = [
    "update",
    "episodes",
    "samples",
    "mean_return",
    "mean_coverage",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clipfrac",
    "explained_variance",
    "epochs",
    "seconds",
]
EPISODE_COLUMNS = ["episode", "update", "scene", "category", "return", "steps", "local_steps"]
EPISODE_COLUMNS += ["coverage"]


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    buffer = io.StringIO()
    w = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    with atomic_open(path, "w", newline="") as f:
        f.write(buffer.getvalue())


def train_comparator(
    *,
    kind: str,
    agent_cls,
    agent_config,
    config: ComparatorTrainConfig,
    out: str | Path,
    adapter_fn: AdapterFn,
    card: Card,
    command: str,
    progress: bool = False,
) -> Path:
    """Train a comparator from seeded random weights into ``out`` (see the module docstring).

    Raises:
        ValueError: ``out`` is unusable or already holds a run (before any training).
    """
    out = _fresh_out(out)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(config.seed)
        agent = agent_cls(agent_config)
        agent.train()
        log, seconds = _train_updates(kind, agent, adapter_fn, config, out, progress)
        extra = {
            "train": config.to_dict(),
            "command": command,
            "updates": config.num_updates,
            "seconds": seconds,
        }
        save_comparator(out, agent, kind, extra)
        final = {k: v for k, v in log[-1].items() if k in TRAIN_COLUMNS}
        write_card(out, card, command, config, agent_config, final, seconds)
    finally:
        torch.set_num_threads(threads)
    return out


def _fresh_out(out) -> Path:
    """``out`` as a usable output folder that holds no run yet.

    Raises:
        ValueError: ``out`` is not a path, is unusable, or already holds a run.
    """
    if out is None or not isinstance(out, str | Path):
        raise ValueError(f"out must be a folder path, got {out!r}")
    out = check_output_dir(out, "out")
    held = [name for name in (CONFIG_FILE, TRAIN_LOG, EPISODES_LOG) if (out / name).exists()]
    if held:
        raise ValueError(f"out: {out} already holds a run ({', '.join(held)}); use another folder")
    return out


def _train_updates(
    kind: str,
    agent: nn.Module,
    adapter_fn: AdapterFn,
    config: ComparatorTrainConfig,
    out: Path,
    progress: bool,
) -> tuple[list[dict], float]:
    """Every PPO update of the run, each log written after it; ``(train log rows, seconds)``."""
    from tqdm.auto import tqdm

    optimizer = make_optimizer(agent, config.ppo)
    gen = torch.Generator().manual_seed(config.seed)
    n = config.num_updates
    log, episode_rows = [], []
    t0 = time.perf_counter()
    with tqdm(total=config.episodes, desc=kind, unit="ep", disable=not progress) as bar:
        for update in range(1, n + 1):
            clip = set_progress(optimizer, config.ppo, 1.0 - (update - 1) / n)
            first = (update - 1) * config.episodes_per_update
            episodes = range(first, min(first + config.episodes_per_update, config.episodes))
            buffer, rows = collect_episodes(adapter_fn, agent, config, episodes)
            stats = _ppo_step(agent, optimizer, buffer, config.ppo, clip, gen)
            for row in rows:
                row["update"] = update
            episode_rows += rows
            log.append(
                {
                    "update": update,
                    "episodes": episodes.stop,
                    "samples": len(buffer),
                    "mean_return": float(np.mean([r["return"] for r in rows])),
                    "mean_coverage": float(np.mean([r["coverage"] for r in rows])),
                    **stats,
                    "seconds": time.perf_counter() - t0,
                }
            )
            _write_csv(out / TRAIN_LOG, TRAIN_COLUMNS, log)
            _write_csv(out / EPISODES_LOG, EPISODE_COLUMNS, episode_rows)
            bar.update(len(episodes))
    return log, time.perf_counter() - t0


def _ppo_step(
    agent: nn.Module,
    optimizer: torch.optim.Optimizer,
    buffer: RolloutBuffer,
    ppo: PPOConfig,
    clip: float,
    gen: torch.Generator,
) -> dict:
    """One :func:`~.ppo.ppo_update` on ``buffer`` (its stats), or ``{}`` for fewer than two
    transitions."""
    if len(buffer) <= 1:
        return {}
    rollout = buffer.stacked()
    obs = rollout["obs"]
    if ppo.bucket_minibatches and "node_mask" in obs:
        rollout["sizes"] = obs["node_mask"].sum(-1)
    return ppo_update(agent, optimizer, rollout, torch.zeros(1), ppo, clip, gen)
