"""The budget-relative episode metrics on hand-made curves, and the regime and start poses in
the evaluation tables."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from cso_tutorial.cli import main
from cso_tutorial.evaluation.runner import (
    EPISODE_COLUMNS,
    Task,
    check_folder_sensor,
    make_tasks,
    run_task,
    run_tasks,
)
from cso_tutorial.exploration import start_pose
from cso_tutorial.exploration.metrics import BUDGET_FRACTIONS, EpisodeResult
from cso_tutorial.world import generate_floorplan

#: The columns ``episodes.csv`` had before these metrics; they keep their order and places.
OLDER_COLUMNS = (
    "policy",
    "scene",
    "category",
    "seed",
    "final_coverage",
    "steps_to_90",
    "path_to_90_m",
    "mean_planning_ms",
    "p95_planning_ms",
    "steps_to_95",
    "path_to_95_m",
    "steps",
    "path_m",
    "explored_m2",
    "decisions",
    "termination",
    "wall_s",
    "map_path",
    "map_id",
    "max_steps",
    "key",
)


def _result(coverage, max_steps, decision_step=None, path=None) -> EpisodeResult:
    c = np.asarray(coverage, float)
    step = np.arange(len(c))
    path = np.asarray(path if path is not None else step * 0.25, float)
    ms = np.ones(0 if decision_step is None else len(decision_step))
    return EpisodeResult(
        "p",
        "m",
        step,
        c * 100.0,
        c,
        path,
        ms,
        ms,
        0 * ms,
        0.0,
        "coverage",
        max_steps=max_steps,
        decision_step=None if decision_step is None else np.asarray(decision_step),
    )


# Steps 0 .. 8, then the episode ended (coverage goal); budget 16.
CURVE = [0.1, 0.3, 0.5, 0.7, 0.85, 0.91, 0.96, 0.98, 0.995]


def test_steps_and_path_to_90_95_99():
    r = _result(CURVE, 16, path=[0, 1, 2, 3, 4, 5, 6, 7, 8.5])
    assert (r.steps_to(0.90), r.steps_to(0.95), r.steps_to(0.99)) == (5, 6, 8)
    assert (r.path_to(0.90), r.path_to(0.95), r.path_to(0.99)) == (5.0, 6.0, 8.5)
    s = r.summary()
    assert (s["steps_to_99"], s["path_to_99_m"]) == (8, 8.5)
    assert _result(CURVE[:8], 16).summary()["steps_to_99"] is None


def test_coverage_at_fractions_of_the_budget_carries_the_end_forward():
    r = _result(CURVE, 16)
    # floor(f * 16) = 4, 8, 12, 16: the curve at 4 and 8, then its final value carried forward.
    assert [r.coverage_at(f) for f in BUDGET_FRACTIONS] == [0.85, 0.995, 0.995, 0.995]
    s = r.summary()
    assert [s[f"coverage_at_{p}"] for p in (25, 50, 75, 100)] == [0.85, 0.995, 0.995, 0.995]
    # A budget of 10 steps: floor(2.5) = 2, floor(5) = 5, floor(7.5) = 7, 10.
    assert [_result(CURVE, 10).coverage_at(f) for f in BUDGET_FRACTIONS] == [0.5, 0.91, 0.98, 0.995]
    with pytest.raises(ValueError, match="fraction"):
        r.coverage_at(1.5)


def test_area_under_the_coverage_curve_over_the_budget():
    r = _result(CURVE, 16)
    c = np.array(CURVE)
    by_hand = (np.sum(0.5 * (c[1:] + c[:-1])) + 8 * c[-1]) / 16  # trapezoids, then flat
    assert r.coverage_auc() == pytest.approx(by_hand)
    assert r.summary()["coverage_auc"] == round(by_hand, 4)
    # Known from the start: 1; nothing ever: 0; a ramp 0 -> 1 over the whole budget: 1/2.
    assert _result([1.0, 1.0], 5).coverage_auc() == pytest.approx(1.0)
    assert _result([0.0, 0.0, 0.0], 2).coverage_auc() == 0.0
    assert _result(np.linspace(0, 1, 11), 10).coverage_auc() == pytest.approx(0.5)
    # Steps past the budget (a longer run than the budget given) are cut off.
    assert _result(np.linspace(0, 1, 11), 5).coverage_auc() == pytest.approx(0.25)


def test_decisions_to_90_counts_the_decisions_before_the_crossing():
    # Decisions at local steps 0, 2, 4 and 7; 90 % is first reached at step 5.
    r = _result(CURVE, 16, decision_step=[0, 2, 4, 7])
    assert r.decisions_to(0.90) == 3 and r.summary()["decisions_to_90"] == 3
    assert r.summary()["decisions"] == 4
    assert r.decisions_to(0.999) is None  # never reached
    assert _result([0.95, 0.97], 4, decision_step=[0]).decisions_to(0.90) == 0
    assert _result(CURVE, 16).decisions_to(0.90) is None  # decision steps unknown


def test_episode_columns_keep_the_older_ones_first():
    assert EPISODE_COLUMNS[: len(OLDER_COLUMNS)] == OLDER_COLUMNS
    assert EPISODE_COLUMNS[len(OLDER_COLUMNS) :] == (
        "steps_to_99",
        "path_to_99_m",
        "coverage_at_25",
        "coverage_at_50",
        "coverage_at_75",
        "coverage_at_100",
        "coverage_auc",
        "decisions_to_90",
        "sensor",
        "start_x",
        "start_y",
        "start_yaw",
    )


def test_run_task_records_the_regime_the_start_and_the_new_metrics():
    plan = generate_floorplan("small", 300)
    rows = []
    for policy in ("greedy-dist", "greedy-info"):
        task = Task(policy, "small-300", "small", 1, plan_category="small", plan_seed=300)
        rows.append(run_task(Task(**{**task.__dict__, "sensor": "depth"})).row)
    want = start_pose(plan, 1)
    for row in rows:
        assert row["sensor"] == "depth" and set(row) == set(EPISODE_COLUMNS)
        assert (row["start_x"], row["start_y"], row["start_yaw"]) == tuple(
            round(v, 4) for v in want
        )
        assert 0.0 < row["coverage_auc"] <= row["coverage_at_100"] <= 1.0
        assert row["decisions_to_90"] <= row["decisions"]


class _Scene:
    def __init__(self, category, seed):
        self.category, self.seed, self.name = category, seed, f"{category}-{seed}"


def test_tasks_take_a_regime_and_episodes_are_start_poses():
    tasks = make_tasks(["random"], [_Scene("small", 300)], episodes=3, sensor="depth")
    assert [t.seed for t in tasks] == [0, 1, 2] and {t.sensor for t in tasks} == {"depth"}
    with pytest.raises(ValueError, match="sensor must be one of lidar, depth"):
        make_tasks(["random"], [_Scene("small", 300)], sensor="sonar")


def test_a_folder_of_one_regime_is_not_resumed_in_the_other(tmp_path, capsys):
    out = tmp_path / "ev"
    argv = ["evaluate", "--policies", "random", "--scenes", "1", "--max-steps", "4"]
    argv += ["--episodes", "1", "--workers", "1", "--no-gifs", "--out", str(out)]
    assert main(argv + ["--sensor", "depth"]) == 0
    with (out / "episodes.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["sensor"] == "depth"
    before = (out / "episodes.csv").read_bytes()
    assert main(argv + ["--sensor", "lidar"]) == 2
    assert "holds episodes of the depth regime, not 'lidar'" in capsys.readouterr().err
    assert (out / "episodes.csv").read_bytes() == before
    with pytest.raises(ValueError, match="one results folder holds one regime"):
        check_folder_sensor(out, "lidar")
    with pytest.raises(ValueError, match="depth regime"):
        run_tasks(make_tasks(["random"], [_Scene("small", 300)], max_steps=4, sensor="lidar"), out)
    check_folder_sensor(out, "depth")  # the same regime resumes
    assert main(argv) == 0  # depth, evaluate's default
    assert "0 episodes run" in capsys.readouterr().out
