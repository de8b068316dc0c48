"""DAgger: the learner drives, the expert (a heuristic or the privileged oracle) labels."""

from __future__ import annotations

import pytest
import torch

from cso_tutorial.cso.agents import CsoAgent
from cso_tutorial.cso.imitation import behaviour_cloning, collect_dagger, merge_demos
from cso_tutorial.exploration import ExplorationEnv, GreedyInfoPolicy, make_config
from cso_tutorial.exploration.oracle import OraclePolicy
from cso_tutorial.exploration.scenes import scenes


def _env(max_steps: int = 150) -> ExplorationEnv:
    cfg = make_config(max_steps=max_steps, map_channels=False)
    return ExplorationEnv(plan=None, category="small", config=cfg)


def _episodes(n: int) -> list[tuple]:
    return [(s.floorplan(), 10 + k) for k, s in enumerate(scenes("train", ["small"])[:n])]


def test_a_dagger_round_labels_the_states_the_learner_visits():
    torch.manual_seed(0)
    env, agent, gen = _env(), CsoAgent(), torch.Generator().manual_seed(0)
    first = collect_dagger(env, agent, GreedyInfoPolicy(), _episodes(2), generator=gen)
    n = len(first["actions"])
    assert n > 4 and first["nodes"].shape[0] == first["driven"].shape[0] == n
    rows = torch.arange(n)
    assert first["action_mask"][rows, first["actions"]].all()  # labels are valid frontiers
    assert first["action_mask"][rows, first["driven"]].all()
    assert (first["driven"] != first["actions"]).any()  # an untrained learner drives elsewhere
    before = behaviour_cloning(agent, first, epochs=1, generator=gen)["bc_accuracy"]
    second = collect_dagger(env, agent, GreedyInfoPolicy(), _episodes(2), beta=1.0, generator=gen)
    assert torch.equal(second["driven"], second["actions"])  # beta = 1: the expert drives
    both = merge_demos(first, second)
    assert len(both["actions"]) == n + len(second["actions"])
    after = behaviour_cloning(agent, both, epochs=15, generator=gen)["bc_accuracy"]
    assert after > before


def test_the_oracle_labels_a_dagger_round_end_to_end():
    env, agent = _env(max_steps=80), CsoAgent()
    oracle = OraclePolicy(samples=1, max_candidates=2, horizon_steps=40)
    demos = collect_dagger(env, agent, oracle, _episodes(1), generator=torch.Generator())
    rows = torch.arange(len(demos["actions"]))
    assert len(rows) >= 1 and oracle.env is env
    assert demos["action_mask"][rows, demos["actions"]].all()


def test_bad_arguments():
    with pytest.raises(ValueError, match="beta must be in"):
        collect_dagger(_env(), CsoAgent(), GreedyInfoPolicy(), [], beta=1.5)
    with pytest.raises(ValueError, match="at least one"):
        merge_demos()
