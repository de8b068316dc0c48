"""The cross-entropy search of the greedy blend's weights (the search stage of train-cso)."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
import torch

from cso_tutorial.cso.actor import ActorConfig
from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig
from cso_tutorial.cso.search import cem_generation, model_steps_to, score_weights
from cso_tutorial.cso.train import TrainConfig, search_episodes, train
from cso_tutorial.exploration.scenes import scenes


def test_cem_finds_the_minimum_of_a_quadratic():
    rng = np.random.default_rng(0)
    target = np.array([1.0, 1.0])  # 1.4 starting spreads away
    mean, std = np.array([2.0, 0.0]), np.ones(2)
    for _ in range(25):
        mean, std, cands, scores = cem_generation(
            mean, std, rng, 8, lambda c: ((c - target) ** 2).sum(axis=1), min_std=0.01
        )
        assert scores.shape == (8,) and cands.shape == (8, 2)
    assert np.allclose(mean, target, atol=0.05)


def test_candidates_are_scored_on_the_same_episodes_and_the_first_is_the_mean():
    rng = np.random.default_rng(1)
    seen = []

    def score(c):
        seen.append(c.copy())
        return c[:, 0]

    mean = np.array([1.0, -1.0])
    cem_generation(mean, np.ones(2), rng, 6, score)
    assert np.array_equal(seen[0][0], mean)
    with pytest.raises(ValueError, match="search_population must be >= 4"):
        TrainConfig(search_population=3)
    with pytest.raises(ValueError, match="needs the greedy-mix prior"):
        TrainConfig(search_generations=1)


def test_model_scores_are_deterministic_and_pair_the_episodes():
    agent = CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-mix")))
    episodes = [(scenes("train", ["small"])[0], 7), (scenes("train", ["small"])[1], 8)]
    cands = np.array([[2.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    a, decisions = score_weights(agent, cands, episodes, "depth", workers=2)
    b, _ = score_weights(agent, cands, episodes, "depth", workers=1)
    assert (
        decisions >= 6 and np.array_equal(a, b) and a[0] == a[1]
    )  # same weights, same episodes: same score
    assert agent.actor.prior_weights.tolist() == [2.0, 0.0]  # the agent is left alone
    from cso_tutorial.cso.search import model_env

    steps, reached, _ = model_steps_to(agent, model_env("depth"), episodes[0][0].floorplan(), 7)
    assert (
        reached
        and steps
        == a[0] * 2 - model_steps_to(agent, model_env("depth"), episodes[1][0].floorplan(), 8)[0]
    )


def test_the_search_stage_runs_end_to_end_and_keeps_the_better_on_validation(tmp_path):
    config = TrainConfig(
        episodes=0,
        val_every=0,
        search_generations=1,
        search_population=4,
        search_episodes=2,
        dagger_val_scenes=1,
        sensor="depth",
        workers=2,
        agent=CsoAgentConfig(actor=ActorConfig(prior="greedy-mix")),
    )
    assert search_episodes(config, 1) == search_episodes(config, 1) != search_episodes(config, 2)
    out = train(config, tmp_path / "run", progress=False)
    rows = list(csv.DictReader(open(out / "search_log.csv")))
    assert [r["generation"] for r in rows] == ["1", "0"]
    kept = rows[0]["kept"] or rows[1]["kept"]
    saved = json.loads((out / "search" / "gen_1.json").read_text())
    from cso_tutorial.cso.checkpoint import load_agent

    agent, meta = load_agent(out)
    expect = saved["mean"] if kept == "searched" else [2.0, 0.0]
    assert agent.actor.prior_weights.tolist() == pytest.approx(expect)
    assert float(rows[0]["val_steps_to_95"]) >= float(rows[1]["val_steps_to_95"]) or (
        kept == "searched"
    )
    assert meta["search"][0]["generation"] == 1
    assert torch.is_tensor(agent.actor.prior_weights)
    # A run that reuses the saved generation counts the time it took, not the reload's.
    assert saved["seconds"] > 0 and float(rows[0]["seconds"]) >= saved["seconds"]
    again = tmp_path / "again"
    again.mkdir()
    shutil.copytree(out / "search", again / "search")
    with pytest.warns(UserWarning, match="holds no checkpoint"):
        train(config, again, resume=True, progress=False)
    rerun = list(csv.DictReader(open(again / "search_log.csv")))
    assert rerun[0]["mean_a"] == rows[0]["mean_a"]
    assert float(rerun[0]["seconds"]) >= saved["seconds"]
    # A generation saved before generations recorded their time says its time is left out.
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    shutil.copytree(out / "search", legacy / "search")
    old = {k: v for k, v in saved.items() if k != "seconds"}
    (legacy / "search" / "gen_1.json").write_text(json.dumps(old))
    with pytest.warns(UserWarning, match="has no 'seconds'"):
        train(config, legacy, resume=True, progress=False)
