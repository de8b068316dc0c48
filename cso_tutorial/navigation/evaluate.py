"""Evaluation on fixed seeded episodes: success, collision and timeout rates, path efficiency.

Any object with an SB3-style ``predict(obs, deterministic=True) -> (action, state)`` is a policy
here: an SB3 model or :class:`~cso_tutorial.navigation.baseline.GapFollower`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

from .episode import GOAL_RADIUS, Outcome


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation episode.

    Attributes:
        seed: The ``reset(seed=...)`` value.
        success: Reached the goal.
        collision: Ended by a beam below 0.25 m or physical contact.
        timeout: Truncated at the step limit.
        out_of_range: Ended by the simplified env's range limit.
        steps: Steps taken.
        ret: Undiscounted return.
        path_length: Metres driven.
        start_distance: Straight-line start-goal distance, metres.
    """

    seed: int
    success: bool
    collision: bool
    timeout: bool
    out_of_range: bool
    steps: int
    ret: float
    path_length: float
    start_distance: float

    @property
    def outcome(self) -> Outcome:
        """How the episode ended, as an :class:`~cso_tutorial.navigation.episode.Outcome`."""
        if self.success:
            return Outcome.SUCCESS
        if self.collision:
            return Outcome.COLLISION
        if self.out_of_range:
            return Outcome.OUT_OF_RANGE
        if self.timeout:
            return Outcome.TIMEOUT
        return Outcome.RUNNING

    @property
    def path_ratio(self) -> float:
        """Path length over the shortest a success can be, the straight-line start distance less
        the goal radius (a straight drive to the goal's edge gives 1); NaN unless successful."""
        if not self.success:
            return float("nan")
        return self.path_length / max(self.start_distance - GOAL_RADIUS, 1e-9)


def run_episode(env: gym.Env, policy, seed: int, deterministic: bool = True) -> EpisodeResult:
    """Roll out one episode from ``env.reset(seed=seed)`` with ``policy.predict``.

    With ``deterministic=False`` an SB3 policy samples its actions from torch's global generator,
    which is seeded with ``seed`` first so that the episode is reproducible.
    """
    if hasattr(policy, "reset"):
        policy.reset()
    if not deterministic:
        import torch

        torch.manual_seed(int(seed))
    obs, info = env.reset(seed=int(seed))
    ret, steps = 0.0, 0
    while True:
        action, _ = policy.predict(obs, deterministic=deterministic)
        obs, reward, terminated, truncated, info = env.step(action)
        ret += reward
        steps += 1
        if terminated or truncated:
            break
    return EpisodeResult(
        int(seed),
        bool(info["success"]),
        bool(info["collision"]),
        bool(truncated),
        bool(info["out_of_range"]),
        steps,
        ret,
        float(info["path_length"]),
        float(info["start_distance"]),
    )


def evaluate(
    env: gym.Env, policy, seeds: Iterable[int], deterministic: bool = True
) -> list[EpisodeResult]:
    """One :func:`run_episode` per seed, in order."""
    return [run_episode(env, policy, s, deterministic) for s in seeds]


def summarise(results: list[EpisodeResult]) -> dict[str, float]:
    """Rates and means over episodes: success, collision, timeout, out-of-range rates, mean
    steps and return, and the mean path ratio over successful episodes (NaN if none)."""
    if not results:
        raise ValueError("summarise needs at least one EpisodeResult")
    ratios = [r.path_ratio for r in results if r.success]
    return {
        "episodes": len(results),
        "success_rate": float(np.mean([r.success for r in results])),
        "collision_rate": float(np.mean([r.collision for r in results])),
        "timeout_rate": float(np.mean([r.timeout for r in results])),
        "out_of_range_rate": float(np.mean([r.out_of_range for r in results])),
        "mean_steps": float(np.mean([r.steps for r in results])),
        "mean_return": float(np.mean([r.ret for r in results])),
        "path_ratio": float(np.mean(ratios)) if ratios else float("nan"),
    }


def results_table(results: list[EpisodeResult]) -> list[dict]:
    """Rows (dicts) of per-episode results, e.g. for ``csv.DictWriter``."""
    return [asdict(r) | {"path_ratio": r.path_ratio} for r in results]
