"""Paired bootstrap statistics on hand-made cases whose answers are known."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from cso_tutorial.evaluation.stats import (
    BETTER,
    NO_DIFFERENCE,
    WORSE,
    bootstrap_interval,
    bootstrap_ratio_interval,
    paired_difference,
    per_scene_means,
    verdict,
)


def test_constant_differences_give_a_point_interval():
    assert bootstrap_interval([3.0, 3.0, 3.0, 3.0]) == (3.0, 3.0, 3.0)


def test_two_values_interval_is_their_range():
    # Resampled means of [-1, 1] are -1, 0, 1 with probabilities 1/4, 1/2, 1/4: the 2.5 % and
    # 97.5 % points are -1 and 1.
    assert bootstrap_interval([-1.0, 1.0]) == (0.0, -1.0, 1.0)


def test_interval_matches_the_exact_bootstrap_distribution():
    values = np.array([1.0, 2.0, 6.0])
    exact = np.array([np.mean(c) for c in itertools.product(values, repeat=3)])  # 27 resamples
    lo_exact, hi_exact = np.quantile(exact, [0.025, 0.975], method="inverted_cdf")
    mean, lo, hi = bootstrap_interval(values, n_boot=200_000)
    assert mean == 3.0
    assert lo == pytest.approx(lo_exact, abs=1e-9) and hi == pytest.approx(hi_exact, abs=1e-9)


def test_same_seed_same_interval_and_bad_input():
    x = np.random.default_rng(1).normal(size=20)
    assert bootstrap_interval(x, seed=4) == bootstrap_interval(x, seed=4)
    with pytest.raises(ValueError, match="non-empty"):
        bootstrap_interval([])
    with pytest.raises(ValueError, match="finite"):
        bootstrap_interval([1.0, float("nan")])
    with pytest.raises(ValueError, match="level"):
        bootstrap_interval([1.0], level=1.5)


def test_verdict_needs_the_interval_to_exclude_zero():
    assert verdict(-3.0, -1.0) == BETTER  # fewer steps
    assert verdict(1.0, 3.0) == WORSE
    assert verdict(-1.0, 2.0) == NO_DIFFERENCE
    assert verdict(0.01, 0.02, lower_is_better=False) == BETTER  # more coverage
    assert verdict(0.0, 0.5) == NO_DIFFERENCE  # touching zero is not excluding it


def rows(policy, values):
    """Episode rows: values[scene] = list over starts."""
    return [
        {"policy": policy, "scene": scene, "seed": str(k), "steps_to_95": "" if v is None else v}
        for scene, vs in values.items()
        for k, v in enumerate(vs)
    ]


def test_paired_difference_averages_starts_then_pairs_scenes():
    data = rows("cso", {"a": [10, 14], "b": [20, 22], "c": [None, 30]}) + rows(
        "greedy-info", {"a": [15, 15], "b": [25, 25], "c": [30, 30]}
    )
    # Scene c is left out (one start never reached 95 %); a: 12 - 15, b: 21 - 25.
    assert per_scene_means(data, "cso", "steps_to_95") == {"a": 12.0, "b": 21.0}
    d = paired_difference(data, "cso", "greedy-info", "steps_to_95")
    assert d.n_scenes == 2 and d.mean == -3.5
    assert (d.lo, d.hi) == (-4.0, -3.0)  # the range of two values, as above
    assert d.relative == pytest.approx(-3.5 / 20.0)
    # Resampling the two scenes gives the ratios (-3-3)/30, (-3-4)/40 and (-4-4)/50.
    assert (d.relative_lo, d.relative_hi) == (pytest.approx(-0.2), pytest.approx(-0.16))
    assert d.verdict == BETTER
    with pytest.raises(ValueError, match="no scene"):
        paired_difference(data, "cso", "random", "steps_to_95")


def test_ratio_interval_on_constant_ratios_and_bad_input():
    assert bootstrap_ratio_interval([1.0, 2.0], [10.0, 20.0]) == (0.1, 0.1, 0.1)
    with pytest.raises(ValueError, match="one length"):
        bootstrap_ratio_interval([1.0], [1.0, 2.0])


def test_paired_table_by_category_marks_privileged_policies():
    from cso_tutorial.evaluation.report import paired_table

    def ep(policy, scene, cat, seed, steps, cov):
        return {
            "policy": policy,
            "scene": scene,
            "category": cat,
            "seed": str(seed),
            "steps_to_95": str(steps),
            "final_coverage": str(cov),
        }

    rows = [
        ep("greedy-info", "s1", "small", 0, 100, 0.99),
        ep("greedy-info", "m1", "middle", 0, 200, 0.97),
        ep("oracle", "s1", "small", 0, 80, 0.99),
        ep("oracle", "m1", "middle", 0, 150, 0.99),
    ]
    table = {(r["policy"], r["category"], r["metric"]): r for r in paired_table(rows)}
    assert set(table) == {
        ("oracle", c, m)
        for c in ("small", "middle", "all")
        for m in ("steps_to_95", "final_coverage")
    }
    small = table[("oracle", "small", "steps_to_95")]
    assert small["privileged"] and small["mean_diff"] == -20.0 and small["relative"] == -0.2
    both = table[("oracle", "all", "steps_to_95")]
    assert both["scenes"] == 2 and both["mean_diff"] == -35.0 and both["verdict"] == BETTER
    assert both["relative"] == round(-70 / 300, 4)
    cov = table[("oracle", "all", "final_coverage")]
    assert cov["mean_diff"] == 0.01 and cov["verdict"] == NO_DIFFERENCE  # resamples of (0, 0.02)
    assert paired_table([r for r in rows if r["policy"] == "oracle"]) == []  # no baseline


def test_training_seeds_pool_per_scene_and_start():
    from cso_tutorial.evaluation.stats import pool_training_seeds

    rows = [
        {"policy": "s0", "scene": "a", "seed": 0, "category": "small", "steps_to_95": 10},
        {"policy": "s1", "scene": "a", "seed": 0, "category": "small", "steps_to_95": 14},
        {"policy": "s0", "scene": "b", "seed": 0, "category": "large", "steps_to_95": 30},
        {"policy": "s1", "scene": "b", "seed": 0, "category": "large", "steps_to_95": ""},
        {"policy": "s0", "scene": "c", "seed": 1, "category": "large", "steps_to_95": 5},
        {"policy": "gi", "scene": "a", "seed": 0, "category": "small", "steps_to_95": 99},
    ]
    pooled = pool_training_seeds(rows, ["s0", "s1"], "cso", ["steps_to_95"])
    assert [(r["scene"], r["steps_to_95"]) for r in pooled] == [("a", 12.0), ("b", "")]
    assert {r["policy"] for r in pooled} == {"cso"}


def test_paired_table_against_cso_names_cso_as_the_baseline():
    from cso_tutorial.evaluation.report import CSO_BASELINE, paired_table

    rows = [
        {"policy": p, "scene": s, "category": "small", "seed": "0", "steps_to_95": str(v)}
        for p, s, v in [
            ("cso", "s1", 100),
            ("cso", "s2", 120),
            ("ans", "s1", 130),
            ("ans", "s2", 150),
            ("greedy-info", "s1", 110),
        ]
    ]
    table = {(r["policy"], r["category"]): r for r in paired_table(rows, baseline=CSO_BASELINE)}
    assert {r["baseline"] for r in table.values()} == {"cso"}
    assert table[("ans", "all")]["mean_diff"] == 30.0  # slower than CSO on both scenes
    assert table[("ans", "all")]["verdict"] == WORSE
    assert table[("greedy-info", "all")]["scenes"] == 1  # only the scene both ran


def test_starts_pair_within_each_scene_not_across_the_run():
    # Scene "a": the baseline ran start 0 only (a partial run); scene "b": both ran starts 0, 1.
    # Pairing on the starts shared across the run ({0, 1}) would average the policy's "a" over
    # both starts, (10 + 90) / 2 = 50, against the baseline's 10 at start 0 alone.
    rows = [
        {"policy": "p", "scene": "a", "seed": 0, "m": 10.0},
        {"policy": "p", "scene": "a", "seed": 1, "m": 90.0},
        {"policy": "b", "scene": "a", "seed": 0, "m": 10.0},
        {"policy": "p", "scene": "b", "seed": 0, "m": 30.0},
        {"policy": "p", "scene": "b", "seed": 1, "m": 50.0},
        {"policy": "b", "scene": "b", "seed": 0, "m": 20.0},
        {"policy": "b", "scene": "b", "seed": 1, "m": 20.0},
    ]
    d = paired_difference(iter(rows), "p", "b", "m")
    # Per scene: "a" 10 - 10 = 0 (start 0 only), "b" 40 - 20 = 20: mean 10 (not (40 + 20) / 2).
    assert d.n_scenes == 2 and d.mean == pytest.approx(10.0)
    assert (d.lo, d.hi) == pytest.approx((0.0, 20.0))
