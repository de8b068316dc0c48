"""``python -m cso_tutorial explore``: files, columns and clear failures ."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from PIL import Image

from cso_tutorial.cli import main
from cso_tutorial.commands.explore import CSV_COLUMNS
from cso_tutorial.settings import data_dir
from cso_tutorial.world import generate_floorplan, save_map

SUMMARY_KEYS = {
    "policy",
    "map",
    "steps",
    "final_coverage",
    "steps_to_90",
    "path_to_90_m",
    "mean_planning_ms",
    "p95_planning_ms",
}


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    folder = tmp_path_factory.mktemp("maps")
    return save_map(generate_floorplan("small", 2), folder / "small-2.yaml")


def test_explore_writes_the_four_files(tmp_path, small_map):
    out = tmp_path / "run"
    rc = main(
        [
            "explore",
            "--map",
            str(small_map),
            "--policy",
            "greedy-dist",
            "--seed",
            "0",
            "--max-steps",
            "300",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    with open(out / "coverage.csv") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(data[:, 0], np.arange(len(data)))  # one row per local step
    assert np.all(np.diff(data[:, 2]) >= 0) and np.all(np.diff(data[:, 3]) >= 0)
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["policy"] == "greedy-dist" and summary["map"] == str(small_map)
    assert summary["steps"] == len(data) - 1 <= 300
    assert summary["final_coverage"] == pytest.approx(data[-1, 2], abs=1e-4)
    assert summary["final_coverage"] >= 0.9
    with Image.open(out / "exploration.gif") as gif:
        assert gif.n_frames > 1
    assert (out / "coverage.png").stat().st_size > 0


def test_explore_generated_category(tmp_path):
    out = tmp_path / "gen"
    assert (
        main(
            [
                "explore",
                "--category",
                "small",
                "--seed",
                "3",
                "--policy",
                "random",
                "--max-steps",
                "40",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["map"] == "generated:small:3" and summary["steps"] <= 40


def test_bad_map_path_fails_before_any_work(tmp_path, capsys):
    out = tmp_path / "never"
    missing = tmp_path / "nope.yaml"
    assert main(["explore", "--map", str(missing), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "Traceback" not in err
    assert not out.exists()
    broken = tmp_path / "broken.yaml"
    broken.write_text("resolution: 0.05\norigin: [0, 0, 0]\n")  # no image field
    assert main(["explore", "--map", str(broken), "--out", str(out)]) == 2
    assert "image" in capsys.readouterr().err
    assert not out.exists()


def test_unknown_policy_fails_before_any_work(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["explore", "--policy", "teleport", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown policy 'teleport'" in err and "greedy-dist" in err
    assert not out.exists()


def test_map_and_category_are_exclusive(tmp_path):
    with pytest.raises(SystemExit):
        main(["explore", "--map", "x.yaml", "--category", "small"])


def test_same_seed_same_files(tmp_path):
    args = [
        "explore",
        "--category",
        "small",
        "--seed",
        "4",
        "--policy",
        "greedy-info",
        "--max-steps",
        "60",
    ]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "a" / "coverage.csv").read_text() == (
        tmp_path / "b" / "coverage.csv"
    ).read_text()


def test_explore_runs_on_the_shipped_slam_like_map(tmp_path):
    # The map made like a ROS SLAM run (unknown outside, fuzzy walls, arbitrary origin): a short
    # budget here; the full run is the slow test below.
    slam = data_dir() / "maps" / "slam-like-office.yaml"
    argv = ["explore", "--map", str(slam), "--sensor", "lidar", "--max-steps", "60"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["steps"] == 60 and s["final_coverage"] > 0.2


@pytest.mark.slow
def test_explore_covers_the_shipped_slam_like_map(tmp_path):
    slam = data_dir() / "maps" / "slam-like-office.yaml"
    argv = ["explore", "--map", str(slam), "--sensor", "lidar", "--policy", "greedy-dist"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "summary.json").read_text())["final_coverage"] >= 0.95


def test_the_default_policy_follows_the_shipped_results_of_the_regime(tmp_path, monkeypatch):
    from cso_tutorial import settings
    from cso_tutorial.commands import explore as explore_cmd

    folder = tmp_path / "results" / "exploration" / "depth"
    folder.mkdir(parents=True)
    monkeypatch.setattr(settings, "data_dir", lambda: tmp_path)
    header = "policy,privileged,baseline,category,metric,verdict\n"
    for verdict, expect in (("better", "cso"), ("no difference measured", "greedy-dist")):
        (folder / "paired.csv").write_text(
            header + f"cso,False,greedy-info,all,steps_to_95,{verdict}\n"
        )
        assert explore_cmd.default_policy("depth") == expect
    assert explore_cmd.default_policy("lidar") == "greedy-dist"  # no results there
