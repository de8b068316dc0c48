"""The stable-baselines3 callbacks of the navigation study, one job each.

:func:`~cso_tutorial.navigation.study.train_run` hands them to ``model.learn``:

* :class:`CurveLogger` writes the learning curve (``curve.csv``).
* :class:`Checkpointer` saves ``model.zip`` and its counters (``state.json``) so a killed run
  resumes.
* :class:`GoalCurriculum` widens the goal distances of the training envs by phase of the budget.
* :class:`SuccessRateCurriculum` moves them up and down by the recent training success rate
  (:class:`SuccessCurriculum` holds the rule, free of SB3).
* :class:`BestCheckpoint` validates the policy now and then and keeps the best as
  ``best_model.zip``.

The two checkpointing callbacks save through a ``save(model, path)`` function (default: the SB3
zip alone), so the study can write the files that
:func:`~cso_tutorial.navigation.policy.load_policy` needs beside the zip.

Every callback that acts "every N steps" fires on the first step at or past the next multiple of
N, counted from the model's step counter (so a resumed run keeps the same schedule).

Importing this module imports stable-baselines3 (the rest of the package does so only when needed).
"""

from __future__ import annotations

import csv
import json
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from ..files import atomic_path, atomic_write_text


def _next_multiple(steps: int, every: int) -> int:
    """The first multiple of ``every`` strictly above ``steps``."""
    return (steps // every + 1) * every


class CurveLogger(BaseCallback):
    """Append a learning-curve row every ``log_every`` steps.

    Each row holds ``timesteps, episodes, mean_reward, mean_length, success_rate, wall_s``: the
    means over the last ``window`` finished episodes and the training wall time in seconds.

    Args:
        path: The CSV file (created with a header if missing, appended to otherwise).
        log_every: Steps between rows.
        window: Finished episodes averaged per row.
        wall_offset: Wall time of earlier sessions of a resumed run, seconds.
        episodes: Episodes finished by earlier sessions of a resumed run.
    """

    FIELDS = ("timesteps", "episodes", "mean_reward", "mean_length", "success_rate", "wall_s")

    def __init__(
        self,
        path: Path,
        log_every: int,
        window: int = 100,
        wall_offset: float = 0.0,
        episodes: int = 0,
    ) -> None:
        super().__init__()
        self.path, self.log_every, self.window = Path(path), int(log_every), int(window)
        self.rewards: deque = deque(maxlen=window)
        self.lengths: deque = deque(maxlen=window)
        self.success: deque = deque(maxlen=window)
        self.wall_offset = wall_offset
        self.episodes = episodes
        self._next = 0
        self._written = 0

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self._written = self.num_timesteps
        self._next = _next_multiple(self.num_timesteps, self.log_every)
        if not self.path.exists():
            with self.path.open("w", newline="") as fh:
                csv.writer(fh).writerow(self.FIELDS)

    def wall(self) -> float:
        """Training wall time so far, seconds (earlier sessions included)."""
        return self.wall_offset + time.perf_counter() - self._t0

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            ep = info.get("episode")  # set by the Monitor wrapper when an episode ends
            if ep is not None:
                self.episodes += 1
                self.rewards.append(ep["r"])
                self.lengths.append(ep["l"])
                self.success.append(float(info.get("is_success", False)))
        if self.num_timesteps >= self._next:
            self._next += self.log_every
            self.write_row()
        return True

    def write_row(self) -> None:
        """Append the current row (nothing before the first finished episode or twice a step)."""
        if not self.rewards or self.num_timesteps <= self._written:
            return
        self._written = self.num_timesteps
        row = (
            self.num_timesteps,
            self.episodes,
            float(np.mean(self.rewards)),
            float(np.mean(self.lengths)),
            float(np.mean(self.success)),
            round(self.wall(), 2),
        )
        with self.path.open("a", newline="") as fh:
            csv.writer(fh).writerow(row)


class EveryNSteps(BaseCallback):
    """Call :meth:`fire` at every multiple of ``every`` environment steps (resume-aware: the
    first call after a resume is at the next multiple)."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every = int(every)
        self._next = 0

    def _on_training_start(self) -> None:
        self._next = _next_multiple(self.num_timesteps, self.every)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            self.fire()
        return True

    def fire(self) -> None:
        raise NotImplementedError


def save_zip(model, path: Path) -> None:
    """The default ``save`` of the checkpointing callbacks: the SB3 zip, atomically."""
    with atomic_path(path) as tmp:
        model.save(tmp)


class Checkpointer(EveryNSteps):
    """Save ``model.zip`` and ``state.json`` every ``every`` steps, so a killed run resumes.

    ``state.json`` holds ``timesteps``, ``wall_s`` (seconds) and ``episodes``, read from ``curve``,
    plus what ``state()`` returns (e.g. the success-rate curriculum's level).

    Args:
        out: The run folder.
        every: Steps between checkpoints.
        curve: The run's :class:`CurveLogger` (wall time and episode count).
        save: ``save(model, path)`` writes the checkpoint (default :func:`save_zip`).
        state: ``state() -> dict`` of more counters for ``state.json`` (default none).
    """

    def __init__(
        self,
        out: Path,
        every: int,
        curve: CurveLogger,
        save: Callable[[Any, Path], None] = save_zip,
        state: Callable[[], dict] | None = None,
    ) -> None:
        super().__init__(every)
        self.out, self.curve = Path(out), curve
        self.save_fn, self.state_fn = save, state

    def fire(self) -> None:
        self.save()

    def save(self) -> None:
        """Write the checkpoint now."""
        self.save_fn(self.model, self.out / "model.zip")
        state = {
            "timesteps": int(self.num_timesteps),
            "wall_s": self.curve.wall(),
            "episodes": self.curve.episodes,
        }
        if self.state_fn is not None:
            state |= self.state_fn()
        atomic_write_text(self.out / "state.json", json.dumps(state))


def set_goal_distance(venv, goal_distance: tuple[float, float]) -> None:
    """Set the goal distance of every env of ``venv`` (through all wrappers; see
    :meth:`~cso_tutorial.navigation.complex_env.ShortRangeNavEnv.set_goal_distance`)."""
    venv.env_method("set_goal_distance", tuple(goal_distance))


class GoalCurriculum(BaseCallback):
    """Set the training envs' ``goal_distance`` by phase of the step budget.

    (Before this used :func:`set_goal_distance`, it set the attribute with ``VecEnv.set_attr``,
    which under gymnasium 1.x reaches only the ``Monitor`` wrapper: the envs kept their 1-10 m
    goals and runs with ``curriculum=True`` trained without a curriculum.)

    Args:
        total: The run's step budget.
        phases: ``(fraction of the budget where it starts, (min, max) goal distance in metres)``
            per phase, the first starting at 0.
    """

    def __init__(self, total: int, phases: Sequence[tuple[float, tuple[float, float]]]) -> None:
        super().__init__()
        self.total = int(total)
        self.phases = tuple(phases)
        self.phase = -1

    def phase_at(self, steps: int) -> int:
        """The phase of the run's ``steps``-th step."""
        frac = steps / self.total
        return max(k for k, (start, _) in enumerate(self.phases) if frac >= start)

    def goal_distance_at(self, steps: int) -> tuple[float, float]:
        """The goal distances of the run's ``steps``-th step."""
        return self.phases[self.phase_at(steps)][1]

    def _on_step(self) -> bool:
        phase = self.phase_at(self.num_timesteps)
        if phase != self.phase:
            self.phase = phase
            set_goal_distance(self.training_env, self.phases[phase][1])
        return True


class SuccessCurriculum:
    """The goal-distance level, moved by the success rate of the last ``window`` episodes.

    Levels are goal-distance ranges from easy to hard. After every ``window`` finished episodes
    of the current level (a full window) the rate is checked: at least ``up`` moves one level
    up, at most ``down`` one level down (never past either end), and either move empties the
    window, so the next decision rests on episodes of the new level only (up to the episodes the
    envs had already begun). Between the two thresholds the window slides and the level stays.

    Args:
        levels: ``(min, max)`` goal distances in metres, easiest first.
        up: Success rate that moves up, in ``(0, 1]``.
        down: Success rate that moves down, in ``[0, up)``.
        window: Finished episodes per decision (>= 1).
        level: The starting level (a resumed run's).

    Raises:
        ValueError: An argument outside the values above.
    """

    def __init__(
        self,
        levels: Sequence[tuple[float, float]],
        up: float = 0.9,
        down: float = 0.5,
        window: int = 100,
        level: int = 0,
    ) -> None:
        self.levels = tuple((float(a), float(b)) for a, b in levels)
        if not self.levels:
            raise ValueError("levels must hold at least one (min, max) goal distance")
        if not (0 <= down < up <= 1):
            raise ValueError(f"need 0 <= down < up <= 1, got down={down}, up={up}")
        if int(window) < 1 or not 0 <= int(level) < len(self.levels):
            raise ValueError(
                f"window must be >= 1 and level in [0, {len(self.levels)}), got {window}, {level}"
            )
        self.up, self.down, self.window = float(up), float(down), int(window)
        self.level = int(level)
        self.recent: deque = deque(maxlen=self.window)

    @property
    def goal_distance(self) -> tuple[float, float]:
        """The goal distances of the current level."""
        return self.levels[self.level]

    def record(self, success: bool) -> int:
        """Count one finished episode; return the level change (+1, -1 or 0)."""
        self.recent.append(bool(success))
        if len(self.recent) < self.window:
            return 0
        rate = sum(self.recent) / self.window
        step = 0
        if rate >= self.up and self.level < len(self.levels) - 1:
            step = 1
        elif rate <= self.down and self.level > 0:
            step = -1
        if step:
            self.level += step
            self.recent.clear()
        return step


class SuccessRateCurriculum(BaseCallback):
    """Drive the training envs' goal distance with a :class:`SuccessCurriculum`.

    Every finished training episode (``info["episode"]``, set by ``Monitor``) is recorded with its
    ``info["is_success"]``; on a level change the envs get the new goal distances and a row
    ``timesteps, episodes, level, min_m, max_m`` is appended to ``log`` (if given). At the start
    of training (of every session of a resumed run) the envs get the current level's distances
    and the log a row with them.

    Args:
        curriculum: The rule and its current level.
        log: A CSV file of the level changes, or None.
        episodes: Episodes finished by earlier sessions of a resumed run (for the log).
    """

    FIELDS = ("timesteps", "episodes", "level", "min_m", "max_m")

    def __init__(
        self, curriculum: SuccessCurriculum, log: Path | None = None, episodes: int = 0
    ) -> None:
        super().__init__()
        self.curriculum = curriculum
        self.log = None if log is None else Path(log)
        self.episodes = int(episodes)

    def _on_training_start(self) -> None:
        set_goal_distance(self.training_env, self.curriculum.goal_distance)
        if self.log is not None and not self.log.exists():
            self._write(self.FIELDS)
        self._write_level()

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if info.get("episode") is None:
                continue
            self.episodes += 1
            if self.curriculum.record(info.get("is_success", False)):
                set_goal_distance(self.training_env, self.curriculum.goal_distance)
                self._write_level()
        return True

    def _write_level(self) -> None:
        lo, hi = self.curriculum.goal_distance
        self._write((self.num_timesteps, self.episodes, self.curriculum.level, lo, hi))

    def _write(self, row) -> None:
        if self.log is not None:
            with self.log.open("a", newline="") as fh:
                csv.writer(fh).writerow(row)


class BestCheckpoint(EveryNSteps):
    """Validate the policy every ``every`` steps and keep the best one as ``best_model.zip``.

    Each validation appends ``timesteps, success_rate`` to ``selection.csv``; a new best also
    rewrites ``best.json`` (its ``timesteps`` and ``success_rate``). A resumed run starts from the
    best rate in ``best.json``.

    Args:
        out: The run folder.
        every: Steps between validations.
        validate: ``validate(model) -> success rate`` in ``[0, 1]``.
        save: ``save(model, path)`` writes ``best_model.zip`` (default :func:`save_zip`).
    """

    def __init__(
        self,
        out: Path,
        every: int,
        validate: Callable[[Any], float],
        save: Callable[[Any, Path], None] = save_zip,
    ) -> None:
        super().__init__(every)
        self.out, self.validate_fn, self.save_fn = Path(out), validate, save
        path = self.out / "best.json"
        self.best = json.loads(path.read_text())["success_rate"] if path.exists() else -1.0

    def fire(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Validate now; save the model if it beats the best so far."""
        rate = self.validate_fn(self.model)
        with (self.out / "selection.csv").open("a", newline="") as fh:
            csv.writer(fh).writerow((self.num_timesteps, rate))
        if rate > self.best:
            self.best = rate
            self.save_fn(self.model, self.out / "best_model.zip")
            atomic_write_text(
                self.out / "best.json",
                json.dumps({"timesteps": int(self.num_timesteps), "success_rate": self.best}),
            )


class UpdateThreads(BaseCallback):
    """Torch on ``threads`` threads for the model's gradient updates and on one for its rollouts
    (``RunSpec.update_threads``).

    SB3 collects a rollout between ``on_rollout_start`` and ``on_rollout_end`` and then updates
    the model; the env workers wait during the update, so its matrix products can use both cores
    of a two-core machine. After training torch is back on one thread.
    """

    def __init__(self, threads: int) -> None:
        super().__init__()
        self.threads = threads

    def _on_rollout_start(self) -> None:
        import torch

        torch.set_num_threads(1)

    def _on_rollout_end(self) -> None:
        import torch

        torch.set_num_threads(self.threads)

    def _on_training_end(self) -> None:
        import torch

        torch.set_num_threads(1)

    def _on_step(self) -> bool:
        return True
