"""DAgger with a privileged expert, over worker processes: the imitation stage of ``train-cso``.

The stage (``TrainConfig.dagger_rounds > 0``) runs after the optional warm start and before PPO:

1. **label**: the learner explores ``dagger_episodes`` training episodes (random starts, its
   sampling policy; with probability ``dagger_beta`` per decision the expert's choice is driven
   instead) and the expert (by default the lookahead oracle, which reads the ground truth) labels
   every state visited (:func:`~.imitation.collect_dagger`); the episodes are spread over
   ``workers`` processes, each seeded by its episode index alone, so the labels do not depend on
   the number of workers;
2. **aggregate and fit**: the labels of every round so far are merged and the actor is fitted to
   them by behaviour cloning (:func:`~.imitation.behaviour_cloning`, the masked cross-entropy);
3. **validate**: the deterministic learner explores the validation scenes from the plan's start
   in the pymunk env, scored by the mean steps to 95 % coverage (the metric of the comparison;
   an episode that never gets there counts its whole step budget); the best round so far is
   the one kept (round 0: the weights before any label, e.g. exactly Greedy-Info with the prior).

Resumable by round: each round writes its labels (``dagger/labels_<r>.pt``, tensors only) and
its fitted weights (``dagger/round_<r>/``); a resumed run reloads the rounds it finds and goes
on from the next.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..exploration.env import make_config
from ..exploration.factory import shared_env
from ..exploration.scenes import Scene
from ..parallel import map_in_order
from .agents import CsoAgent, CsoAgentConfig
from .imitation import GRAPH_KEYS, collect_dagger


def _env(sensor: str, max_local_steps: int | None, random_start: bool):
    """This worker's labelling env (:func:`~cso_tutorial.exploration.factory.shared_env`)."""
    cfg = make_config(
        sensor=sensor, max_steps=max_local_steps, random_start=random_start, map_channels=False
    )
    return shared_env(cfg, category="middle")


def _agent(agent_config: dict, state: dict) -> CsoAgent:
    agent = CsoAgent(CsoAgentConfig.from_dict(agent_config))
    agent.load_state_dict(state)
    return agent.eval()


@dataclass(frozen=True)
class LabelJob:
    """One DAgger episode for a worker: the learner drives, ``expert`` labels every state."""

    agent_config: dict
    state: dict
    expert: str
    scene: Scene
    reset_seed: int
    sample_seed: int
    sensor: str
    max_steps: int | None
    beta: float


@dataclass(frozen=True)
class ScoreJob:
    """One validation episode of the deterministic learner for a worker."""

    agent_config: dict
    state: dict
    scene: Scene
    sensor: str


def _label_one(job: LabelJob) -> dict[str, torch.Tensor]:
    """One labelled episode (runs in a worker)."""
    from ..exploration.policies import make_policy

    torch.set_num_threads(1)
    env = _env(job.sensor, job.max_steps, True)
    agent = _agent(job.agent_config, job.state)
    gen = torch.Generator().manual_seed(job.sample_seed)
    episodes = [(job.scene.floorplan(), job.reset_seed)]
    return collect_dagger(env, agent, make_policy(job.expert), episodes, job.beta, gen)


def _score_one(job: ScoreJob) -> dict:
    """One validation episode of the deterministic learner (runs in a worker)."""
    from ..exploration.metrics import run_episode
    from ..exploration.policies import GlobalPolicy

    scene, sensor = job.scene, job.sensor
    torch.set_num_threads(1)
    agent = _agent(job.agent_config, job.state)

    class _Greedy(GlobalPolicy):
        def select(self, obs, info):
            return agent.act({k: obs[k] for k in GRAPH_KEYS})

    from ..exploration.env import ExplorationEnv, make_config, start_pose

    plan = scene.floorplan()
    config = make_config(sensor=sensor, map_channels=False)
    env = ExplorationEnv(plan=plan, config=config)
    start = start_pose(plan, 0, config)
    summary = run_episode(env, _Greedy(), seed=0, start=start).summary()
    return {
        "scene": scene.name,
        "steps_to_95": summary["steps_to_95"],
        "steps": summary["steps"],
        "final_coverage": summary["final_coverage"],
    }


def label_episodes(
    agent: CsoAgent,
    expert: str,
    episodes: list[tuple[Scene, int, int]],
    sensor: str,
    max_local_steps: int | None,
    beta: float = 0.0,
    workers: int = 1,
) -> dict[str, torch.Tensor]:
    """One DAgger round's labels: ``agent`` drives each ``(scene, reset_seed, sample_seed)``
    (random starts), the registered policy ``expert`` labels every state.

    Returns:
        The merged :func:`~.imitation.collect_dagger` records, in episode order, plus
        ``episode``: the index in ``episodes`` of each state.
    """
    cfg = agent.config.to_dict()
    state = {k: v.detach().clone() for k, v in agent.state_dict().items()}
    jobs = [
        LabelJob(cfg, state, expert, scene, reset_seed, sample_seed, sensor, max_local_steps, beta)
        for scene, reset_seed, sample_seed in episodes
    ]
    parts = map_in_order(_label_one, jobs, workers)
    merged = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
    merged["episode"] = torch.cat(
        [torch.full((len(p["actions"]),), i, dtype=torch.long) for i, p in enumerate(parts)]
    )
    return merged


def validate_steps(
    agent: CsoAgent, val_scenes: list[Scene], sensor: str, workers: int = 1
) -> tuple[float, list[dict]]:
    """Mean steps to 95 % of the deterministic learner over ``val_scenes`` (plan's start, the
    env's step budget; an episode short of 95 % counts its local steps), and the rows."""
    cfg = agent.config.to_dict()
    state = {k: v.detach().clone() for k, v in agent.state_dict().items()}
    rows = map_in_order(_score_one, [ScoreJob(cfg, state, s, sensor) for s in val_scenes], workers)
    values = [r["steps_to_95"] if r["steps_to_95"] is not None else r["steps"] for r in rows]
    return float(np.mean(values)), rows


def save_labels(path: Path, labels: dict[str, torch.Tensor]) -> None:
    """Write a round's labels (a dict of tensors) atomically."""
    from .checkpoint import save_torch

    path.parent.mkdir(parents=True, exist_ok=True)
    save_torch(path, labels)


#: Largest label file read back, bytes (a round's labels grow with ``dagger_episodes``; they are
#: the run's own files, so the bound is only against a damaged or foreign file).
MAX_LABELS_BYTES = 4 << 30


def load_labels(path: Path) -> dict[str, torch.Tensor]:
    """A round's labels, loaded without running code (``weights_only``), at most
    :data:`MAX_LABELS_BYTES`; checked."""
    from .checkpoint import torch_load

    labels, _ = torch_load(path, MAX_LABELS_BYTES, "cso_tutorial.cso.dagger.MAX_LABELS_BYTES")
    need = (*GRAPH_KEYS, "actions")
    if not isinstance(labels, dict) or any(k not in labels for k in need):
        raise ValueError(f"{path}: not a DAgger label file (needs the keys {', '.join(need)})")
    n = {int(labels[k].shape[0]) for k in need}
    if len(n) != 1:
        raise ValueError(f"{path}: the label tensors disagree on the number of states ({n})")
    return labels
