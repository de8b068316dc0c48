"""Training the CSO global policy with PPO on generated scenes (``train-cso``).

One PPO update consumes the transitions of ``episodes_per_update`` whole episodes, one global
step (one frontier decision) per transition:

0. Optionally (``bc_policy``) the actor is first fitted to a heuristic teacher's choices on
   ``bc_episodes`` training episodes (:mod:`~.imitation`); the default run starts from random
   weights.
1. Episode ``k`` explores the training scene ``scene_for_episode(config, k)``: drawn from the train
   split (:mod:`~.scenes`) by a generator seeded with ``(seed, k)``; during the first
   ``curriculum_fraction`` of the run only small and middle scenes (short episodes, quick signal),
   afterwards all four categories in the split's proportions. The start pose is random
   (``random_start``) and the episode is capped at ``max_local_steps`` local steps (truncation is
   bootstrapped with the critic's value of the final state).
2. The agent samples frontiers from ``Pi_mask(f | s)``; the env returns the explored-area reward.
   A global step lasts ``k`` local steps, ``k`` between 1 and K = 25 (it ends early when the goal
   is reached or its frontier explored), so with ``gamma_per_local_step`` the transition is
   discounted by ``gamma_per_local_step ** k`` (a semi-MDP): area found sooner *in time* is worth
   more, which is what coverage curves measure. A constant per-decision discount would instead
   favour decisions that find much area each, however long they take.
3. :func:`~.ppo.ppo_update` runs GAE and the clipped-surrogate epochs. With ``workers > 1``
   only the actor's side runs at once: the next episodes need nothing else, so the critic's
   epochs (:class:`~.ppo.CriticUpdate`) run in one of the rollout workers beside them, and the
   episodes are valued by the updated critic when both are done. The weights are those of
   running the whole update first (to rounding; bit for bit at one update thread), and a
   checkpoint or a validation always sees a whole update.
4. Every ``val_every`` updates (and once before training) the deterministic policy explores the
   first validation scenes; the weights with the best mean coverage over the validation budget
   (area under the coverage curve, :func:`evaluate_policy`) so far are saved as the output
   folder's ``agent.pt`` (the untrained weights stay there if no update beats them).

Output folder: ``config.json`` + ``agent.pt`` (best on validation), ``train_log.csv`` (one row per
update), ``episodes.csv`` (one row per episode) and ``latest/``, the checkpoint ``--resume``
continues from, bit for bit (the scene and reset seed of each episode depend only on its index):
the newest weights with the optimiser and generator state, written before the first episode
(update 0, after the warm start and the initial validation), after the first update, every
``checkpoint_every`` updates and after the last.

Interruptions (Ctrl-C, a crash) lose at most the updates since the last checkpoint:

- every file is written atomically, and ``latest/train_state.pt`` alone restores the run, so a
  checkpoint is the old one or the new one, never a mix (:mod:`~.checkpoint`);
- the logs are appended to; on resume their rows after the checkpoint, and a last line cut short,
  are dropped;
- a run stopped before its first checkpoint left no logs: ``--resume`` starts it from the
  beginning (with a warning), and so does a new run in that folder.

``--resume`` continues the stored run with its stored settings: settings that differ raise a
ValueError naming each field with both values, except that ``episodes`` may grow (the run is
extended, with a warning, see :func:`resume_config`) and ``checkpoint_every`` may change.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch

from ..exploration.factory import make_env
from .checkpoint import save_checkpoint
from .episodes import (
    CsoEpisodeAdapter,
    bc_scene,
    env_config,
    evaluate_policy,
    run_training_episode,
    scene_for_episode,
    validation_scenes,
)
from .ppo import set_progress
from .ppo_stage import (
    collect_rollouts,
    run_critic_here,
    save_latest,
    update_policy,
    validate_and_keep_best,
    validate_initial,
)
from .rollout import value_episode
from .run_state import (
    EPISODES_LOG,
    LATEST,
    RESUMABLE_CHANGES,
    RESUME_KEYS,
    TRAIN_LOG,
    UPDATE_COLUMNS,
    TrainRun,
    append_csv,
    has_checkpoint,
    maybe_resume,
    new_run,
    prepare_run,
    resume_config,
    stored_config,
    truncate_csv,
)
from .stages import REFERENCE, search_episodes, stages_before_ppo
from .train_config import (
    CRITIC_INPUTS,
    EARLY_CATEGORIES,
    EXPLORABLE_CHANNEL,
    ROLLOUTS,
    VAL_METRICS,
    TrainConfig,
    default_agent,
    default_ppo,
)

#: The training API, importable from here (each piece lives in the module named above).
__all__ = [
    "CRITIC_INPUTS",
    "EARLY_CATEGORIES",
    "EPISODES_LOG",
    "EXPLORABLE_CHANNEL",
    "LATEST",
    "RESUMABLE_CHANGES",
    "RESUME_KEYS",
    "ROLLOUTS",
    "TRAIN_LOG",
    "VAL_METRICS",
    "CsoEpisodeAdapter",
    "TrainConfig",
    "bc_scene",
    "default_agent",
    "default_ppo",
    "env_config",
    "evaluate_policy",
    "has_checkpoint",
    "resume_config",
    "run_training_episode",
    "scene_for_episode",
    "search_episodes",
    "stored_config",
    "train",
    "truncate_csv",
    "validation_scenes",
    "value_episode",
]


def train(
    config: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
) -> Path:
    """Run (or resume) a training run into ``out``; returns the folder.

    The steps (:func:`start_run`): check the folder (:func:`prepare_run`), restore the run
    (:func:`maybe_resume`) or start one (:func:`new_run`, then the initial validation and a first
    checkpoint); then per update (:func:`train_update`) collect episodes
    (:func:`collect_rollouts`), run PPO (:func:`update_policy`), validate
    (:func:`validate_and_keep_best`), log, and checkpoint (:func:`save_latest`).

    Args:
        config: the run's settings; on resume they must match the stored ones, except that
            ``episodes`` may grow (see :func:`resume_config`).
        out: output folder (see the module docstring).
        resume: continue from ``out/latest`` (or start from the beginning if the run stopped
            before its first checkpoint).
        progress: show a tqdm progress bar over episodes.
        command: the command line, stored in ``config.json``.

    Raises:
        FileNotFoundError: ``resume`` and ``out`` does not exist.
        ValueError: ``out`` is unusable or holds another run, or the settings differ from the
            resumed run's (all before any training).
    """
    from tqdm.auto import tqdm

    torch.set_num_threads(1)
    out = Path(out)
    run, env, val_list = start_run(config, out, resume, progress, command or "")
    config = run.config
    t0 = time.perf_counter() - run.seconds
    with tqdm(
        total=config.episodes,
        initial=run.update * config.episodes_per_update,
        desc="train-cso",
        unit="ep",
        disable=not progress,
        file=sys.stderr,
    ) as bar:
        pending = None  # (critic epochs, log row) of the last update, run beside the episodes
        for update in range(run.update + 1, config.num_updates + 1):
            pending = train_update(run, env, val_list, update, bar, pending, t0)
    if not config.val_every:
        save_checkpoint(out, run.agent, {**run.extra(), "update": config.num_updates})
    return out


def start_run(
    config: TrainConfig, out: Path, resume: bool, progress: bool, command: str
) -> tuple[TrainRun, object, list]:
    """``(run, env, validation scenes)`` ready for the first update to come: the resumed run
    (:func:`maybe_resume`), or a new one (:func:`new_run`, the stages before PPO, the initial
    validation and the checkpoint of update 0); the KL penalty's reference loaded if asked."""
    resume = prepare_run(out, resume)
    run = maybe_resume(config, out, resume, command)
    if run is None:
        run = new_run(config, out, command, progress)
        stages_before_ppo(run, progress)
    config = run.config
    cfg = env_config(
        config.max_local_steps, config.random_start, sensor=config.sensor, reward=config.reward
    )
    env = make_env(cfg, model=config.rollouts == "model")
    val_list = validation_scenes(config.val_scenes) if config.val_every else []
    if config.ppo.kl_ref_coef > 0:  # the penalty's reference: the weights PPO starts from
        from .checkpoint import load_agent

        if not resume:
            save_checkpoint(out / REFERENCE, run.agent, {"reference_of": "ppo.kl_ref_coef"})
        run.reference, _ = load_agent(out / REFERENCE)
    if not resume:
        if val_list:
            validate_initial(run, val_list)
        save_latest(run)  # update 0: from here on --resume always has a checkpoint
    return run, env, val_list


def train_update(
    run: TrainRun, env, val_list: list, update: int, bar, pending: tuple | None, t0: float
) -> tuple | None:
    """Update ``update`` of the run: its episodes (beside the last update's critic epochs, if
    ``pending``), PPO, validation, the log row and the checkpoint; returns what is pending now
    (this update's critic epochs and log row, to run beside the next episodes), or None."""
    config, out = run.config, run.out
    n_updates = config.num_updates
    set_progress(run.optimizer, config.ppo, 1.0 - (update - 1) / n_updates)
    buffer, rows, critic_stats = collect_rollouts(
        run, env, update, bar, pending[0] if pending else None
    )
    if pending:
        append_csv(out / TRAIN_LOG, UPDATE_COLUMNS, {**pending[1], **critic_stats})
    stats, critic = update_policy(run, buffer)
    log = update_row(update, rows, len(buffer), stats)
    validate = config.val_every and (update % config.val_every == 0 or update == n_updates)
    save = update == 1 or update % config.checkpoint_every == 0 or update == n_updates
    if critic is not None and (config.workers == 1 or validate or save):
        log.update(run_critic_here(run, critic))  # checkpoints hold a whole update
        critic = None
    if validate:
        score = validate_and_keep_best(run, val_list, update)
        if config.val_metric == "steps_to_95":
            log["val_steps_to_95"] = -score
        else:
            log["val_auc"] = score
    log["seconds"] = time.perf_counter() - t0
    if critic is None:
        append_csv(out / TRAIN_LOG, UPDATE_COLUMNS, log)
    bar.set_postfix(
        ret=f"{log['mean_return']:.2f}",
        cov=f"{log['mean_coverage']:.2f}",
        kl=f"{stats.get('approx_kl', float('nan')):.3f}",
    )
    run.update, run.seconds = update, log["seconds"]
    if save:
        save_latest(run)
    # written once its critic epochs have run, beside the next episodes
    return None if critic is None else (critic, log)


def update_row(update: int, rows: list[dict], samples: int, stats: dict) -> dict:
    """The train log's row of an update (before its validation and wall time)."""
    return {
        "update": update,
        "episodes": rows[-1]["episode"] + 1,
        "samples": samples,
        "mean_return": float(np.mean([r["return"] for r in rows])),
        "mean_coverage": float(np.mean([r["coverage"] for r in rows])),
        **stats,
        "val_auc": "",
        "val_steps_to_95": "",
    }
