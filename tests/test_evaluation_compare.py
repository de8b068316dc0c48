"""Reading a run back, its comparison with the CSO paper's claims, the live pair, and the
checkers of notebooks 00 and 09."""

from __future__ import annotations

import csv
import importlib
import json

import numpy as np
import pytest

from cso_tutorial.evaluation import compare, exercises
from cso_tutorial.evaluation.compare import (
    category_means,
    claim_verdict,
    coverage_gap,
    curve_difference,
    early_late,
    load_results,
    markdown_table,
    pivot,
    planning_vs_paper,
    same_rows,
)
from cso_tutorial.exploration.policies import POLICIES


def write_csv(path, rows):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def episode(policy, scene, category):
    return dict(policy=policy, scene=scene, category=category, seed=0, final_coverage=0.9)


def curve(policy, scene, points):
    return [
        dict(policy=policy, scene=scene, category="small", seed=0, step=s, coverage=c)
        for s, c in points
    ]


# ---------------------------------------------------------------------------------- loading
def test_missing_results_name_the_command(tmp_path):
    with pytest.raises(FileNotFoundError, match="python -m cso_tutorial evaluate --out"):
        load_results(tmp_path / "nothing")
    (tmp_path / "episodes.csv").write_text("policy,scene\n")
    with pytest.raises(FileNotFoundError, match="curves.csv missing"):
        load_results(tmp_path)
    (tmp_path / "curves.csv").write_text("policy,scene\n")
    with pytest.raises(ValueError, match="has no episodes"):
        load_results(tmp_path)


def test_load_results_reads_everything(tmp_path):
    write_csv(
        tmp_path / "episodes.csv",
        [episode("b", "m-1", "middle"), episode("a", "s-1", "small"), episode("a", "x", "own")],
    )
    write_csv(tmp_path / "curves.csv", curve("a", "s-1", [(0, 0.5)]))
    (tmp_path / "run.json").write_text(json.dumps({"command": "c", "wall_s_this_run": 3.0}))
    r = load_results(tmp_path)
    assert r.policies == ["a", "b"]
    assert r.categories == ["small", "middle", "own"]
    assert r.run["wall_s_this_run"] == 3.0
    assert r.curves[0]["coverage"] == "0.5"


# ---------------------------------------------------------------------------------- tables
def test_same_rows_compares_numbers_and_blanks():
    mine = [dict(policy="a", steps_to_90=None, final_coverage=0.9)]
    assert same_rows(mine, [dict(policy="a", steps_to_90="", final_coverage="0.9")])
    assert not same_rows(mine, [dict(policy="a", steps_to_90="3", final_coverage="0.9")])
    assert not same_rows(mine, [dict(policy="a", steps_to_90="", final_coverage="0.91")])
    assert not same_rows(mine, [dict(policy="b", steps_to_90="", final_coverage="0.9")])
    assert not same_rows(mine, [])


def test_markdown_table_and_pivot():
    rows = [
        dict(policy="a", category="small", final_coverage="0.5"),
        dict(policy="a", category="all", final_coverage="0.75"),
        dict(policy="b", category="small", final_coverage=""),
    ]
    table = pivot(rows, "final_coverage")
    assert table == [dict(policy="a", small=0.5, all=0.75), dict(policy="b", small=None, all=None)]
    assert markdown_table(table) == (
        "| policy | small | all |\n|---|---|---|\n| a | 0.5 | 0.75 |\n| b | - | - |"
    )
    assert markdown_table([]) == "(no rows)"
    with pytest.raises(ValueError, match="value must be one of"):
        pivot(rows, "nope")


def test_planning_vs_paper_pairs_table_1():
    rows = [
        dict(policy="cso", planning_time_s="0.012"),
        dict(policy="greedy-dist", planning_time_s="0.03"),
        dict(policy="random", planning_time_s="0.01"),
    ]
    cso, greedy, rnd = planning_vs_paper(rows)
    cso_row = (cso["paper_method"], cso["paper_s"], cso["ours_over_paper"])
    assert cso_row == ("CSO", 0.024, 0.5)
    assert (greedy["paper_s"], greedy["ours_over_paper"]) == (0.015, 2.0)
    assert rnd["paper_s"] is None and rnd["ours_over_paper"] is None


# ---------------------------------------------------------------------------------- curves
def test_early_late_measures_the_seeds_claim():
    x = np.arange(0, 101, 5)  # the kinks (35, 80) are samples: interpolation is exact
    greedy = np.minimum(0.2 + 0.02 * x, 0.9)  # fast early, stalls at 0.9 from step 35
    learned = np.minimum(0.2 + 0.01 * x, 1.0)  # slower, reaches 1.0 at step 80
    curves = {("cso", "small"): (x, learned), ("greedy-dist", "small"): (x, greedy)}
    r = early_late(curves, "cso", "greedy-dist", "small", part=0.25)
    grid = np.arange(101)
    gap = np.minimum(0.2 + 0.01 * grid, 1.0) - np.minimum(0.2 + 0.02 * grid, 0.9)
    assert r["horizon"] == 100
    assert r["early_gap"] == pytest.approx(round(gap[:25].mean(), 4))
    assert r["late_gap"] == pytest.approx(round(gap[-25:].mean(), 4))
    assert r["early_gap"] < 0 < r["late_gap"]
    assert r["max_gap_b"] == pytest.approx(0.35)  # at step 35: 0.55 vs 0.9
    assert r["a_ahead_from"] == 70  # 0.9 = 0.9 at step 70, ahead after
    flipped = early_late(curves, "greedy-dist", "cso", "small")
    assert flipped["a_ahead_from"] is None
    with pytest.raises(ValueError, match="no mean curve"):
        early_late(curves, "cso", "random", "small")
    with pytest.raises(ValueError, match="part must be"):
        early_late(curves, "cso", "greedy-dist", "small", part=0.7)


def test_claim_verdict_with_a_tolerance():
    assert claim_verdict(dict(early_gap=-0.1, late_gap=0.02)) == dict(
        early="b ahead", late="a ahead", holds=True
    )
    assert claim_verdict(dict(early_gap=-0.1, late_gap=0.004)) == dict(
        early="b ahead", late="level", holds=False
    )
    assert claim_verdict(dict(early_gap=0.01, late_gap=-0.01), tol=0.0) == dict(
        early="a ahead", late="b ahead", holds=False
    )
    with pytest.raises(ValueError, match="tol must be"):
        claim_verdict(dict(early_gap=0, late_gap=0), tol=-1)


def test_coverage_gap_holds_the_shorter_curve():
    curves = {
        ("a", "s"): (np.array([0, 10]), np.array([0.2, 0.8])),
        ("b", "s"): (np.array([0, 10, 20]), np.array([0.4, 0.6, 1.0])),
    }
    steps, gap = coverage_gap(curves, "a", "b", "s")
    assert steps.tolist() == list(range(21))
    assert gap[[0, 5, 10, 15, 20]] == pytest.approx([-0.2, 0.0, 0.2, 0.0, -0.2])


def test_category_means_skip_blanks():
    rows = [
        dict(policy="a", category="middle", path_m="4"),
        dict(policy="a", category="small", path_m="1"),
        dict(policy="a", category="small", path_m="2"),
        dict(policy="b", category="small", path_m=""),
    ]
    assert category_means(rows, "path_m") == [
        dict(policy="a", small=1.5, middle=4.0),
        dict(policy="b", small=None, middle=None),
    ]
    with pytest.raises(ValueError, match="column must be one of"):
        category_means(rows, "nope")


def test_curve_difference_on_common_steps():
    a = curve("p", "s", [(0, 0.5), (10, 0.7), (20, 0.9)])
    b = curve("p", "s", [(0, 0.5), (10, 0.75)]) + curve("q", "s", [(0, 0.1)])
    assert curve_difference(a, b) == {("p", "s", "0"): pytest.approx(0.05)}


# ----------------------------------------------------------------------------- live policies
def test_comparison_policies_follow_registry_and_checkpoint(tmp_path, monkeypatch):
    from cso_tutorial.cso import policy as cso_policy

    monkeypatch.setattr(cso_policy, "default_checkpoint", lambda: tmp_path)
    monkeypatch.delitem(POLICIES, "cso", raising=False)
    assert compare.comparison_policies() == ("greedy-dist", "greedy-info")
    (tmp_path / "config.json").write_text("{}")
    assert compare.comparison_policies() == ("greedy-dist", "greedy-info")  # not registered
    monkeypatch.setitem(POLICIES, "cso", "cso_tutorial.cso.policy:make_cso_policy")
    assert compare.comparison_policies() == ("greedy-dist", "cso")
    (tmp_path / "config.json").unlink()
    assert compare.comparison_policies() == ("greedy-dist", "greedy-info")  # no checkpoint


# ------------------------------------------------------------------------------- exercises
def size_category(area):
    return (
        "small"
        if area < 30
        else "middle"
        if area < 100
        else "large"
        if area < 260
        else "super-large"
    )


def early_late_gap(cov_a, cov_b, part):
    n = max(1, round(part * len(cov_a)))
    gap = cov_a - cov_b
    return gap[:n].mean(), gap[-n:].mean()


def mean_curve(episodes, stride):
    horizon = max(int(s[-1]) for s, _ in episodes)
    grid = np.arange(0, horizon + 1, stride)
    return grid, np.mean([np.interp(grid, s, c) for s, c in episodes], axis=0)


def pooled(decisions, mean_ms):
    return float((decisions * mean_ms).sum() / decisions.sum())


def not_yet(*args):
    raise NotImplementedError


@pytest.mark.parametrize(
    ("checker", "right", "wrong"),
    [
        (
            exercises.check_size_category,
            size_category,
            lambda a: "small" if a <= 30 else size_category(a),
        ),
        (exercises.check_early_late_gap, early_late_gap, lambda a, b, p: early_late_gap(b, a, p)),
        (
            exercises.check_mean_curve,
            mean_curve,
            lambda eps, k: (
                mean_curve(eps, k)[0],
                np.mean([np.interp(mean_curve(eps, k)[0], s, c, right=0) for s, c in eps], axis=0),
            ),
        ),
        (exercises.check_pooled_planning_ms, pooled, lambda d, m: float(m.mean())),
    ],
)
def test_checkers_accept_right_reject_wrong(checker, right, wrong):
    assert "correct on all" in checker(right)
    assert "not attempted yet" in checker(not_yet)
    with pytest.raises(AssertionError):
        checker(wrong)


def test_the_policy_table_names_every_registered_policy_once():
    import subprocess
    import sys

    from cso_tutorial.evaluation.catalog import KINDS, POLICY_TABLE

    # The package's own registry, in a fresh process (tests here register policies of their own).
    code = "from cso_tutorial.exploration.policies import policy_names; print(*policy_names())"
    registered = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    names = [row.name for row in POLICY_TABLE]
    assert sorted(names) == registered and len(set(names)) == len(names)
    assert {row.kind for row in POLICY_TABLE} <= set(KINDS)
    for row in POLICY_TABLE:
        module = importlib.import_module(row.module)  # where it lives, as the table says
        if row.comparator:
            assert module.TRAINING.kind.startswith(row.name)
    assert [r.name for r in POLICY_TABLE if r.kind == "privileged"] == ["oracle"]
