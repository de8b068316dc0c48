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
    cfg = make_config(sensor="lidar", max_steps=max_steps, map_channels=False)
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


def _dagger_config(**kw):
    from cso_tutorial.cso.actor import ActorConfig
    from cso_tutorial.cso.agents import CsoAgentConfig
    from cso_tutorial.cso.train import TrainConfig

    base = dict(
        episodes=0,
        dagger_rounds=2,
        dagger_episodes=2,
        dagger_expert="greedy-dist",
        dagger_val_scenes=1,
        max_local_steps=120,
        val_every=0,
        workers=2,
        agent=CsoAgentConfig(actor=ActorConfig(prior="greedy-mix")),
    )
    base.update(kw)
    return TrainConfig(**base)


def test_the_dagger_stage_of_train_cso_runs_end_to_end_and_resumes_by_round(tmp_path, monkeypatch):
    import csv

    from cso_tutorial.cso import dagger
    from cso_tutorial.cso.checkpoint import load_agent
    from cso_tutorial.cso.train import train

    out = train(_dagger_config(), tmp_path / "run", progress=False)
    rows = list(csv.DictReader(open(out / "dagger_log.csv")))
    assert [r["round"] for r in rows] == ["0", "1", "2"]
    assert int(rows[2]["labels_total"]) == int(rows[1]["labels"]) + int(rows[2]["labels"]) > 0
    # Greedy-Dist's labels pull the learned blend towards the distance order.
    fitted, _ = load_agent(out / "dagger" / "round_2")
    w_info, w_dist = fitted.actor.prior_weights.tolist()
    assert w_dist > 0.0 and w_dist > w_info - 2.0
    # The kept weights are the best round on validation (ties: the earlier round).
    scores = [float(r["val_steps_to_95"]) for r in rows]
    best = min(range(3), key=lambda r: (scores[r], r))
    kept, _ = load_agent(out)
    if best > 0:
        ref, _ = load_agent(out / "dagger" / f"round_{best}")
        assert all(
            torch.equal(a, b)
            for a, b in zip(kept.state_dict().values(), ref.state_dict().values(), strict=True)
        )
    # A restart in the same folder reloads both rounds: no episode is labelled again.
    for name in ("config.json", "agent.pt", "dagger_log.csv"):
        (out / name).unlink()
    import shutil

    shutil.rmtree(out / "latest")

    def refuse(*a, **k):
        raise AssertionError("labelled again")

    monkeypatch.setattr(dagger, "label_episodes", refuse)
    again = train(_dagger_config(), out, resume=True, progress=False)
    rows2 = list(csv.DictReader(open(again / "dagger_log.csv")))
    assert [r["val_steps_to_95"] for r in rows2] == [r["val_steps_to_95"] for r in rows]
    with pytest.raises(ValueError, match="other settings"):
        for name in ("config.json", "agent.pt"):
            (out / name).unlink(missing_ok=True)
        shutil.rmtree(out / "latest")
        (out / "dagger_log.csv").unlink()
        train(_dagger_config(dagger_epochs=3), out, resume=True, progress=False)


def test_dagger_settings_are_checked():
    from cso_tutorial.cso.train import TrainConfig

    for field, bad in (("dagger_rounds", -1), ("dagger_episodes", 0), ("workers", 0)):
        with pytest.raises(ValueError, match=f"TrainConfig.{field} must be an integer"):
            TrainConfig(**{field: bad})
    with pytest.raises(ValueError, match="dagger_beta must be in"):
        TrainConfig(dagger_beta=2.0)
