"""Planning time on identical decision states (``evaluation/planning_replay.py``): the recording
replays, every policy gets a row over the same states, the ordering agreement, the untrained
fallback. One small scene, a few decisions."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cso_tutorial.evaluation import planning_replay as pr
from cso_tutorial.exploration import make_policy
from cso_tutorial.exploration.scenes import scenes

NAMES = ["greedy-dist", "greedy-info", "random", "neural-comapping", "ans", "oracle"]


@pytest.fixture(scope="module")
def states():
    torch.set_num_threads(1)
    return pr.record_states(scenes("val", ("small",))[:2], max_decisions=3, max_steps=300)


@pytest.fixture(scope="module")
def times(states, tmp_path_factory, monkeypatch_module):
    # The learned comparators' checkpoints must be missing, whatever data/ holds.
    empty = tmp_path_factory.mktemp("no-checkpoints")
    for module in ("neural_comapping", "ans"):
        monkeypatch_module.setattr(
            f"cso_tutorial.cso.{module}.default_checkpoint", lambda e=empty: e / "none"
        )
    return pr.time_policies(states, NAMES, repeats=2)


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


def test_states_are_deep_copies_with_the_map_built(states):
    assert len(states) >= 4 and {s.episode for s in states} == {0, 1}
    assert [s.index for s in states if s.episode == 0] == list(range(3))
    assert all(np.asarray(s.obs["map"]).any() for s in states)  # ANS reads it
    assert len({id(s.obs["action_mask"]) for s in states}) == len(states)


@pytest.mark.parametrize("driver", ["greedy-info", "greedy-dist"])
def test_a_deterministic_policy_replays_to_the_rows_the_episode_took(driver):
    recorded = pr.record_states(scenes("val", ("small",))[:1], driver, max_decisions=4)
    policy = make_policy(driver)
    assert [policy.act(s.obs, s.info)[0] for s in recorded] == [s.action for s in recorded]
    row = pr.time_policies(recorded, [driver], repeats=1).row(driver)
    assert row.actions == [s.action for s in recorded]


def test_every_policy_gets_a_row_over_the_same_states(states, times):
    assert [r.name for r in times.rows] == NAMES
    for r in times.rows:
        if r.name == "oracle":
            assert r.skipped and "live env" in r.note and "privileged" in r.note
            continue
        assert r.n_states == len(states) == len(r.per_state_ms) == len(r.actions)
        assert 0 <= r.median_ms <= r.p95_ms and r.mean_ms >= 0
    assert times.state_ms.shape == (len(states),) and np.isfinite(times.state_ms).all()


def test_a_missing_checkpoint_is_timed_on_untrained_weights_and_marked(times):
    for name in ("neural-comapping", "ans"):
        assert times.row(name).note == pr.UNTRAINED
        assert times.row(name).n_states > 0
    assert times.row("greedy-info").note == ""


def test_the_table_sets_the_papers_figure_beside_ours(times):
    table = pr.planning_table(times, scenes="two small scenes")
    assert (
        "| Greedy | 0.015 | greedy-dist |" in table and "| Greedy | 0.015 | greedy-info |" in table
    )
    assert "| ANS | 0.004 | ans |" in table and pr.UNTRAINED in table
    assert "| (ours only) |  | random |" in table
    assert "Ordering agreement" in table


def test_the_csv_rows_hold_the_tables_numbers_and_give_back_its_pairs(times, tmp_path):
    import csv

    rows = pr.times_rows(times)
    assert [r["policy"] for r in rows][:2] == ["greedy-dist", "greedy-info"]  # paper order
    assert all(tuple(r) == pr.TIMES_COLUMNS for r in rows)
    by = {r["policy"]: r for r in rows}
    assert by["ans"]["paper_row"] == "ANS" and by["ans"]["paper_s"] == 0.004
    assert by["random"]["paper_row"] == "" and by["oracle"]["mean_ms"] == ""
    assert float(by["greedy-info"]["mean_ms"]) == round(times.row("greedy-info").mean_ms, 3)
    path = tmp_path / "times.csv"
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=pr.TIMES_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    with path.open() as f:
        back = list(csv.DictReader(f))
    assert pr.pairs_from_rows(back) == pr.paper_pairs(times)  # the same pairs and orders


def test_ordering_agreement_on_a_hand_made_example():
    paper = {"a": 1.0, "b": 2.0, "c": 3.0, "d": 1.0}
    ours = {"a": 5.0, "b": 4.0, "c": 9.0, "d": 0.5, "e": 1.0}
    pairs = pr.ordering_agreement(paper, ours)
    got = {(p.a, p.b): (p.paper, p.ours, p.agree) for p in pairs}
    assert got == {
        ("a", "b"): ("<", ">", False),
        ("a", "c"): ("<", "<", True),
        ("b", "c"): ("<", "<", True),
        ("b", "d"): (">", ">", True),
        ("c", "d"): (">", ">", True),
    }  # (a, d) tie in the paper: no order; e has no paper row
    assert pr.ordering_agreement(paper, {"a": float("nan"), "b": 1.0}) == []


def test_bad_arguments_raise(states):
    with pytest.raises(ValueError, match="policy"):
        pr.record_states([], "nope")
    with pytest.raises(ValueError, match="sensor"):
        pr.record_states([], sensor="sonar")
    with pytest.raises(ValueError, match="max_decisions"):
        pr.record_states([], max_decisions=0)
    with pytest.raises(ValueError, match="privileged"):
        pr.record_states([], "oracle")
    with pytest.raises(ValueError, match="repeats"):
        pr.time_policies(states, ["random"], repeats=0)
    with pytest.raises(ValueError, match="no states"):
        pr.time_policies([], ["random"])
