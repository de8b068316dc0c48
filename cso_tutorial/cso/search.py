"""A cross-entropy search of the greedy blend's two weights: the search stage of ``train-cso``.

With the ``greedy-mix`` prior (:mod:`~.prior`) the actor's base policy is
``a * (Greedy-Info's rank) + b * (Greedy-Dist's rank)``. Policy gradients move ``(a, b)`` slowly:
most decisions of a sampled episode take Greedy-Info's choice, so a batch says little about
``b``. This stage measures the blend directly instead. Each generation:

1. draws ``search_population`` weight pairs from a Gaussian (the first is its mean);
2. runs each, deterministically, on the same ``search_episodes`` training episodes (scenes and
   random start poses drawn for the generation, common to all candidates: paired comparisons)
   in the decision-level model (:class:`~cso_tutorial.exploration.decision_model.ModelRolloutEnv`:
   no physics), to 95 % coverage or the regime's step budget;
3. scores each pair by its mean local steps to 95 % (an episode that never gets there counts its
   budget) and refits the Gaussian to the best quarter (the elite), with a floor on the spread.

The cross-entropy method (Rubinstein 1999; for policies, Szita and Lorincz 2006) is a
derivative-free policy search; here it tunes two numbers, while the GNN residual stays at zero
for a later stage (DAgger or PPO) to train. The generation means are validated in the pymunk env
(the DAgger stage's :func:`~.dagger.validate_steps`) and the best on validation is kept, the
weights before the search included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..exploration.env import make_config
from ..exploration.factory import shared_env
from ..exploration.scenes import Scene
from ..parallel import map_in_order
from .agents import CsoAgent, CsoAgentConfig
from .imitation import GRAPH_KEYS


def model_env(sensor: str):
    """This worker's decision-level model env for scoring candidates
    (:func:`~cso_tutorial.exploration.factory.shared_env`)."""
    cfg = make_config(sensor=sensor, random_start=True, map_channels=False)
    return shared_env(cfg, model=True, category="middle")


def model_steps_to(
    agent: CsoAgent, env, plan, reset_seed: int, target: float = 0.95
) -> tuple[int, bool, int]:
    """Local steps the deterministic ``agent`` needs to ``target`` coverage in ``env`` (a
    :class:`~cso_tutorial.exploration.decision_model.ModelRolloutEnv`) from ``reset_seed``'s
    start: ``(steps, reached, decisions)``, the episode's local steps if it never gets there,
    and the global decisions taken."""
    obs, info = env.reset(seed=reset_seed, options={"plan": plan})
    decisions = 0
    if info["coverage"] >= target:
        return 0, True, decisions
    while np.asarray(obs["action_mask"]).any():
        obs, _, terminated, truncated, info = env.step(agent.act({k: obs[k] for k in GRAPH_KEYS}))
        decisions += 1
        curve = info["local_curve"]
        hit = np.flatnonzero(np.asarray(curve["coverage"]) >= target)
        if hit.size:
            return int(np.asarray(curve["step"])[hit[0]]), True, decisions
        if terminated or truncated:
            break
    return int(info["steps"]), False, decisions


@dataclass(frozen=True)
class CandidateJob:
    """One episode of one candidate weight pair, in the decision-level model, for a worker."""

    agent_config: dict
    state: dict
    weights: tuple[float, float]
    scene: Scene
    reset_seed: int
    sensor: str


def _run_candidate(job: CandidateJob) -> tuple[int, int]:
    torch.set_num_threads(1)
    agent = CsoAgent(CsoAgentConfig.from_dict(job.agent_config))
    agent.load_state_dict(job.state)
    with torch.no_grad():
        agent.actor.prior_weights.copy_(torch.as_tensor(job.weights, dtype=torch.float32))
    steps, _, decisions = model_steps_to(
        agent.eval(), model_env(job.sensor), job.scene.floorplan(), job.reset_seed
    )
    return steps, decisions


def score_weights(
    agent: CsoAgent,
    candidates: np.ndarray,
    episodes: list[tuple[Scene, int]],
    sensor: str,
    workers: int = 1,
) -> tuple[np.ndarray, int]:
    """Mean model steps to 95 % of each weight pair of ``candidates`` (``(P, 2)``) over the same
    ``(scene, reset_seed)`` episodes, ``(P,)``, and the decisions run in all."""
    cfg = agent.config.to_dict()
    state = {k: v.detach().clone() for k, v in agent.state_dict().items()}
    jobs = [
        CandidateJob(cfg, state, tuple(map(float, w)), scene, seed, sensor)
        for w in candidates
        for scene, seed in episodes
    ]
    results = map_in_order(_run_candidate, jobs, workers)
    steps = np.asarray([r[0] for r in results], float)
    return steps.reshape(len(candidates), len(episodes)).mean(axis=1), sum(r[1] for r in results)


def cem_generation(
    mean: np.ndarray,
    std: np.ndarray,
    rng: np.random.Generator,
    population: int,
    score,
    elite_fraction: float = 0.25,
    min_std: float = 0.1,
    smoothing: float = 0.5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One cross-entropy step: ``(new mean, new std, candidates, scores)``; ``score`` maps a
    ``(P, d)`` array to ``(P,)`` costs (lower is better); candidate 0 is ``mean`` itself.

    The elite is the best ``elite_fraction`` of the candidates (at least 3); the new spread is
    ``smoothing`` x the old one plus the rest x the elite's (at least ``min_std``), so that a
    small, noisy elite cannot collapse the search in one generation."""
    candidates = mean + std * rng.standard_normal((population, mean.size))
    candidates[0] = mean
    scores = np.asarray(score(candidates), float)
    n_elite = max(3, int(round(elite_fraction * population)))
    elite = candidates[np.argsort(scores, kind="stable")[:n_elite]]
    new_std = smoothing * std + (1.0 - smoothing) * elite.std(axis=0)
    return elite.mean(axis=0), np.maximum(new_std, min_std), candidates, scores
