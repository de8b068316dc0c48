"""The evaluate command: every file it promises, resumability, and clear failures before work."""

from __future__ import annotations

import csv
import json
import typing

import numpy as np
import pytest

from cso_tutorial.cli import main
from cso_tutorial.evaluation.report import (
    category_table,
    mean_curves,
    planning_table,
    plot_trajectories,
    read_decision_ms,
    row_key,
)
from cso_tutorial.evaluation.runner import (
    EPISODE_COLUMNS,
    Task,
    TaskResult,
    make_tasks,
    map_id,
    run_task,
    run_tasks,
)
from cso_tutorial.world import generate_floorplan
from cso_tutorial.world.mapio import load_map, save_map


def rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_evaluate_writes_every_file_and_resumes(tmp_path, capsys):
    out = tmp_path / "ev"
    argv = [
        "evaluate",
        "--policies",
        "greedy-dist",
        "random",
        "--scenes",
        "2",
        "--max-steps",
        "60",
        "--episodes",
        "1",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    for name in (
        "episodes.csv",
        "curves.csv",
        "by_category.csv",
        "by_category.md",
        "planning_time.csv",
        "planning_time.md",
        "coverage_curves.png",
        "run.json",
    ):
        assert (out / name).is_file(), name
    assert (out / "gifs" / "greedy-dist_small-300.gif").is_file()
    assert (out / "gifs" / "random_small-300.gif").is_file()
    eps = rows(out / "episodes.csv")
    assert [c for c in EPISODE_COLUMNS[:8]] == list(eps[0])[:8]
    assert {(r["policy"], r["scene"]) for r in eps} == {
        (p, s) for p in ("greedy-dist", "random") for s in ("small-300", "small-301")
    }
    assert all(0.0 < float(r["final_coverage"]) <= 1.0 for r in eps)
    assert all(int(r["steps"]) <= 60 for r in eps)
    assert len(list((out / "decisions").glob("*.npy"))) == 4
    assert len(list((out / "trajectories").glob("*.npy"))) == 4
    planning = rows(out / "planning_time.csv")
    assert {r["policy"] for r in planning} == {"greedy-dist", "random"}
    # A second run finds everything done and runs nothing.
    capsys.readouterr()
    assert main(argv + ["--no-gifs"]) == 0
    assert "0 episodes run (4 already done)" in capsys.readouterr().out
    assert len(rows(out / "episodes.csv")) == 4


def test_evaluate_fails_before_work_on_bad_input(tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["evaluate", "--policies", "nope", "--out", str(out)]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err
    assert (
        main(["evaluate", "--policies", "random", "--maps", "missing.yaml", "--out", str(out)]) == 2
    )
    assert "missing.yaml" in capsys.readouterr().err
    assert not (out / "episodes.csv").exists()


def test_tables_and_curves_by_hand():
    eps = [
        dict(
            policy="a",
            category="small",
            final_coverage="1.0",
            steps_to_90="10",
            path_to_90_m="2.0",
            decisions="4",
            mean_planning_ms="10",
            p95_planning_ms="12",
        ),
        dict(
            policy="a",
            category="small",
            final_coverage="0.8",
            steps_to_90="",
            path_to_90_m="",
            decisions="6",
            mean_planning_ms="20",
            p95_planning_ms="30",
        ),
    ]
    (small, overall) = category_table(eps)
    assert small["final_coverage"] == pytest.approx(0.9)
    assert small["reached_90"] == 1 and small["steps_to_90"] == 10.0
    assert overall["category"] == "all"
    (plan,) = planning_table(eps)
    assert plan["p95_ms"] == pytest.approx(21.0)  # median of the episode p95s, without decisions
    (plan,) = planning_table(eps, {"a": np.arange(1.0, 101.0)})
    assert plan["p95_ms"] == pytest.approx(95.05)  # pooled over every decision
    assert plan["mean_ms"] == pytest.approx((4 * 10 + 6 * 20) / 10)
    curves = [
        dict(policy="a", category="small", scene="s", seed="0", step=str(s), coverage=str(c))
        for s, c in ((0, 0.2), (10, 0.6), (20, 1.0))
    ]
    curves += [
        dict(policy="a", category="small", scene="t", seed="0", step=str(s), coverage=str(c))
        for s, c in ((0, 0.4), (10, 0.8))
    ]  # ended early: holds 0.8
    x, y = mean_curves(curves)[("a", "small")]
    assert list(x) == [0, 10, 20]
    assert y == pytest.approx([0.3, 0.7, 0.9])


# ------------------------------------------------------------------------- resume keys
def _two_rooms(tmp_path):
    """Two different maps saved under the same file name, in two folders."""
    a = save_map(generate_floorplan("small", 1), tmp_path / "a" / "room.yaml")
    b = save_map(generate_floorplan("small", 2), tmp_path / "b" / "room.yaml")
    return a, b


def _evaluate_maps(out, maps, max_steps):
    argv = ["evaluate", "--policies", "greedy-dist", "--split", "none", "--maps", *map(str, maps)]
    argv += ["--max-steps", str(max_steps), "--episodes", "1", "--workers", "1"]
    return main(argv + ["--no-gifs", "--out", str(out)])


def test_same_stem_maps_in_two_folders_get_their_own_rows_and_files(tmp_path, capsys):
    a, b = _two_rooms(tmp_path)
    out = tmp_path / "ev"
    assert _evaluate_maps(out, [a, b], 12) == 0
    eps = rows(out / "episodes.csv")
    assert [r["scene"] for r in eps] == ["room", "room"]
    assert len(list((out / "trajectories").glob("*.npy"))) == 2  # neither overwrote the other
    assert len(list((out / "decisions").glob("*.npy"))) == 2
    assert {r["map_id"] for r in eps} == {map_id(load_map(a)), map_id(load_map(b))}
    assert len({r["key"] for r in eps}) == 2
    assert {r["map_path"] for r in eps} == {str(a), str(b)}
    for folder in ("trajectories", "decisions"):
        assert sorted(p.stem for p in (out / folder).glob("*.npy")) == sorted(r["key"] for r in eps)
    # Each trajectory is its own map's: it starts at that map's start.
    for r in eps:
        traj = np.load(out / "trajectories" / f"{r['key']}.npy")
        np.testing.assert_allclose(traj[0], load_map(r["map_path"]).start[:2], atol=1e-5)
    # Resuming with the same maps runs nothing; the curves tell the two episodes apart.
    capsys.readouterr()
    assert _evaluate_maps(out, [a, b], 12) == 0
    assert "0 episodes run (2 already done)" in capsys.readouterr().out
    curves = rows(out / "curves.csv")
    assert {r["key"] for r in curves} == {r["key"] for r in eps}
    assert len(mean_curves(curves)) == 1 and len(rows(out / "episodes.csv")) == 2


def test_a_changed_step_budget_is_refused_not_mixed_into_the_table(tmp_path, capsys):
    a, _ = _two_rooms(tmp_path)
    out = tmp_path / "ev"
    assert _evaluate_maps(out, [a], 8) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    assert _evaluate_maps(out, [a], 15) == 2
    err = capsys.readouterr().err.strip()
    assert "its episodes were run with max_steps = 8, this run has 15" in err
    assert len(err.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert _evaluate_maps(tmp_path / "ev15", [a], 15) == 0  # its own folder


def test_a_map_edited_under_the_same_path_is_refused(tmp_path, capsys):
    a, _ = _two_rooms(tmp_path)
    out = tmp_path / "ev"
    assert _evaluate_maps(out, [a], 8) == 0
    old_id = map_id(load_map(a))
    save_map(generate_floorplan("small", 5), a)  # new content, same file
    capsys.readouterr()
    assert _evaluate_maps(out, [a], 8) == 2
    err = capsys.readouterr().err
    assert f'the map id of {str(a)!r} = "{old_id}", this run has "{map_id(load_map(a))}"' in err
    assert len(rows(out / "episodes.csv")) == 1


def test_a_folder_of_the_older_layout_is_checked_against_its_rows(tmp_path, capsys):
    a, _ = _two_rooms(tmp_path)
    out = tmp_path / "ev"
    assert _evaluate_maps(out, [a], 8) == 0
    (out / "settings.json").unlink()  # as written before settings.json existed
    capsys.readouterr()
    assert _evaluate_maps(out, [a], 9) == 2
    assert "max_steps = 8, this run has 9" in capsys.readouterr().err
    assert _evaluate_maps(out, [a], 8) == 0
    assert json.loads((out / "settings.json").read_text())["max_steps"] == 8


def test_task_keys_name_the_map_and_the_budget(tmp_path):
    a, b = _two_rooms(tmp_path)
    (gen,) = make_tasks(["random"], [_Scene("small", 300)], episodes=1)
    assert gen.key == "random__small-300__generated__steps-default__0"
    t60 = make_tasks(["random"], [], [a, b], max_steps=60)
    assert [t.key for t in t60] == [
        f"random__room__{map_id(load_map(p))}__steps-60__0" for p in (a, b)
    ]
    assert map_id(load_map(a)).startswith("sha-") and len(map_id(load_map(a))) == 16
    # The same map given twice is one task; a copy elsewhere with the same content too.
    copy = save_map(load_map(a), tmp_path / "c" / "room.yaml")
    assert len(make_tasks(["random"], [], [a, a, copy])) == 1


class _Scene:
    def __init__(self, category, seed):
        self.category, self.seed, self.name = category, seed, f"{category}-{seed}"


def test_run_task_returns_its_four_results(tmp_path):
    task = Task(
        "greedy-dist", "small-300", "small", 0, plan_category="small", plan_seed=300, max_steps=5
    )
    result = run_task(task)
    assert typing.get_type_hints(run_task)["return"] is TaskResult
    row, curve, trajectory, decision_ms = result
    assert row["key"] == task.key == curve[0]["key"]
    assert trajectory.shape[1] == 2 and trajectory.dtype == np.float32
    assert decision_ms.shape == (int(row["decisions"]),)


def test_an_older_results_folder_is_read_but_not_resumed_into(tmp_path, capsys):
    out = tmp_path / "old"
    out.mkdir()
    old_columns = [c for c in EPISODE_COLUMNS if c not in ("map_id", "max_steps", "key")]
    row = dict.fromkeys(old_columns, "1")
    row.update(policy="random", scene="small-300", category="small", seed="0")
    with (out / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=old_columns)
        w.writeheader()
        w.writerow(row)
    (out / "decisions").mkdir()
    np.save(out / "decisions" / "random__small-300__0.npy", np.array([1.0, 2.0]))
    # Readable: rows of the older layout find their files by the old names.
    (r,) = rows(out / "episodes.csv")
    assert row_key(r) == "random__small-300__0"
    np.testing.assert_array_equal(read_decision_ms(out, [r])["random"], [1.0, 2.0])
    # Not resumable: a clear error before any work, the old table untouched.
    before = (out / "episodes.csv").read_bytes()
    argv = ["evaluate", "--policies", "random", "--scenes", "1", "--max-steps", "3"]
    assert main(argv + ["--workers", "1", "--no-gifs", "--out", str(out)]) == 2
    assert "older evaluate" in capsys.readouterr().err
    assert (out / "episodes.csv").read_bytes() == before
    with pytest.raises(ValueError, match="older evaluate"):
        run_tasks(make_tasks(["random"], [_Scene("small", 300)], max_steps=3), out)


@pytest.mark.parametrize("layout", ["keyed", "older"])
def test_trajectory_figure_pairs_the_same_episode_by_key(tmp_path, layout):
    out = tmp_path / "ev"
    (out / "trajectories").mkdir(parents=True)
    eps = []
    for policy in ("cso", "greedy-dist"):
        for budget in ("20", "40"):  # two budgets of one scene: two episodes, four files
            r = dict(policy=policy, scene="small-300", category="small", seed="0", map_path="")
            r.update(final_coverage="0.5", path_m="3.0")
            if layout == "keyed":
                r.update(map_id="generated", max_steps=budget)
                r["key"] = f"{policy}__small-300__generated__steps-{budget}__0"
            eps.append(r)
            xy = np.array([[1.0, 1.0], [1.5, float(budget) / 10]], np.float32)
            np.save(out / "trajectories" / f"{row_key(r)}.npy", xy)
    assert plot_trajectories(out, eps, out / "trajectories.png")
    assert (out / "trajectories.png").stat().st_size > 0
    assert plot_trajectories(out, eps[:2], out / "none.png") is False  # cso only: no pair


def test_curve_rows_of_an_unfinished_task_are_dropped_on_resume(tmp_path, capsys):
    a, _ = _two_rooms(tmp_path)
    out = tmp_path / "ev"
    assert _evaluate_maps(out, [a], 6) == 0
    good = (out / "curves.csv").read_text()
    with (out / "curves.csv").open("a", newline="") as f:  # a run stopped between the appends
        f.write("greedy-dist,room,small,0,0,0.1,0.0,greedy-dist__room__sha-x__steps-6__0\r\n")
    assert _evaluate_maps(out, [a], 6) == 0
    assert (out / "curves.csv").read_text() == good


# ------------------------------------------------------------------- option checks
BAD_OPTIONS = [
    (["--scenes", "0"], "--scenes: EvaluationConfig.scenes must be between 1 and 29"),
    (["--scenes", "-1"], "--scenes: EvaluationConfig.scenes must be between 1 and 29"),
    (["--scenes", "30"], "--scenes: EvaluationConfig.scenes must be between 1 and 29"),
    (["--split", "none", "--scenes", "2"], "--scenes: EvaluationConfig.scenes takes the first N"),
    (["--episodes", "0"], "--episodes: EvaluationConfig.episodes must be an integer >= 1, got 0"),
    (["--workers", "0"], "--workers: EvaluationConfig.workers must be an integer >= 1, got 0"),
    (["--workers", "-2"], "--workers: EvaluationConfig.workers must be an integer >= 1, got -2"),
    (["--max-steps", "0"], "--max-steps: EvaluationConfig.max_steps must be an integer >= 1"),
    (["--coverage-goal", "1.5"], "--coverage-goal: EvaluationConfig.coverage_goal must be in"),
]


@pytest.mark.parametrize(("extra", "message"), BAD_OPTIONS)
def test_bad_counts_fail_before_any_work(tmp_path, capsys, extra, message):
    out = tmp_path / "ev"
    # Defaults that keep a wrongly accepted run short: one policy, one step, one worker.
    argv = ["evaluate", "--policies", "random", "--max-steps", "1", "--workers", "1"]
    assert main([*argv, "--no-gifs", *extra, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_an_out_folder_that_is_a_file_fails_before_any_work(tmp_path, capsys):
    out = tmp_path / "results.txt"
    out.write_text("not a folder")
    argv = ["evaluate", "--policies", "random", "--scenes", "1", "--max-steps", "1"]
    assert main([*argv, "--workers", "1", "--no-gifs", "--out", str(out)]) == 2
    assert "--out" in capsys.readouterr().err and out.read_text() == "not a folder"


def test_evaluate_runs_a_named_checkpoint_in_spawned_workers(tmp_path, capsys):
    from cso_tutorial.cso.actor import ActorConfig
    from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig
    from cso_tutorial.cso.checkpoint import save_checkpoint

    ckpt = tmp_path / "blend"
    save_checkpoint(ckpt, CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-mix"))))
    out = tmp_path / "ev"
    argv = ["evaluate", "--split", "val", "--scenes", "2", "--episodes", "1", "--no-gifs"]
    argv += ["--policies", "greedy-info", "--workers", "2", "--out", str(out)]
    assert main([*argv, "--checkpoint", f"blend={ckpt}"]) == 0
    got = {(r["policy"], r["scene"]): r for r in rows(out / "episodes.csv")}
    assert len(got) == 4
    for scene in {s for _, s in got}:  # the untrained blend is exactly Greedy-Info
        a, b = got[("blend", scene)], got[("greedy-info", scene)]
        assert a["steps_to_95"] == b["steps_to_95"] and a["final_coverage"] == b["final_coverage"]
    capsys.readouterr()
    for spec, message in (
        ("blend", "must be NAME=DIR"),
        (f"greedy-info={ckpt}", "the name 'greedy-info' is taken"),
        (f"x={tmp_path / 'none'}", "no CSO checkpoint in"),
    ):
        assert main([*argv, "--checkpoint", spec]) == 2
        assert message in capsys.readouterr().err


def test_the_ablation_counts_every_stage_s_experience(tmp_path):
    import json

    from cso_tutorial.commands.cso_ablation import ROWS, experience

    run = tmp_path / "row"
    run.mkdir()
    meta = {"dagger": [{"labels_total": 0, "seconds": 1.0}, {"labels_total": 30, "seconds": 9.5}]}
    meta.update(bc={"bc_decisions": 7, "seconds": 2.0})
    meta["search"] = [{"decisions": 100, "seconds": 4.0}, {"seconds": 6.0}]
    (run / "config.json").write_text(json.dumps(meta))
    with (run / "train_log.csv").open("w") as f:
        f.write("update,samples,seconds\n1,10,3.0\n2,12,5.5\n")
    assert experience(run) == (10 + 12 + 30 + 7 + 100, 5.5 + 9.5 + 2.0 + 6.0)
    assert all(isinstance(what, str) and args for what, args in ROWS.values())


def test_replace_drops_a_policy_s_episodes_and_runs_them_again(tmp_path, capsys):
    out = tmp_path / "ev"
    argv = ["evaluate", "--split", "val", "--scenes", "1", "--episodes", "1", "--no-gifs"]
    argv += ["--policies", "greedy-info", "random", "--workers", "1", "--out", str(out)]
    argv += ["--max-steps", "60"]
    assert main(argv) == 0
    before = {r["policy"]: r for r in rows(out / "episodes.csv")}
    curves = len(rows(out / "curves.csv"))
    assert main([*argv, "--replace", "random"]) == 0
    assert "dropped 1 earlier episodes of random" in capsys.readouterr().out
    after = rows(out / "episodes.csv")
    assert sorted(r["policy"] for r in after) == ["greedy-info", "random"]  # run again, once
    assert {r["policy"]: r for r in after}["greedy-info"] == before["greedy-info"]
    assert len(rows(out / "curves.csv")) == curves
    keys = {r["key"] for r in after}
    assert {p.stem for p in (out / "trajectories").glob("*.npy")} == keys
    assert main([*argv, "--replace", "oracle"]) == 2
    assert "not among the policies" in capsys.readouterr().err


def test_cso_ablation_trains_a_row_evaluates_it_and_writes_the_table(tmp_path, monkeypatch, capsys):
    from cso_tutorial.commands import cso_ablation

    tiny = ["--dagger-rounds", "1", "--dagger-episodes", "1", "--dagger-expert", "greedy-dist"]
    tiny += ["--episodes", "0", "--val-every", "0", "--val-scenes", "1", "--max-local-steps", "80"]
    monkeypatch.setattr(cso_ablation, "ROWS", {"tiny": ("a tiny DAgger row", tiny)})
    argv = ["cso-ablation", "--out", str(tmp_path / "table"), "--runs", str(tmp_path / "runs")]
    argv += ["--val-scenes", "1", "--workers", "1"]
    assert main(argv) == 0
    table = rows(tmp_path / "table" / "table.csv")
    assert [r["row"] for r in table] == ["tiny", "greedy-dist"]
    assert int(table[0]["decisions"]) > 0 and table[0]["scenes"] == "1"
    assert (tmp_path / "runs" / "tiny" / "dagger_log.csv").is_file()
    first = (tmp_path / "table" / "table.csv").read_text()
    assert main(argv) == 0  # trained and evaluated already: the same table, nothing re-run
    assert (tmp_path / "table" / "table.csv").read_text() == first


def test_a_coverage_goal_is_keyed_runs_past_the_default_and_is_not_mixed(tmp_path):
    scene = [_Scene("small", 300)]
    (full,) = make_tasks(["greedy-dist"], scene, sensor="lidar", coverage_goal=1)
    assert full.key == "greedy-dist__small-300__generated__steps-default__goal-1__0"
    (default,) = make_tasks(["greedy-dist"], scene, sensor="lidar")
    assert default.key == "greedy-dist__small-300__generated__steps-default__0"
    a, b = run_task(default).row, run_task(full).row
    assert a["termination"] == "coverage" and a["final_coverage"] >= 0.98
    # Without the 0.98 stop the episode goes on (to full coverage, the last reachable
    # frontier or the budget).
    assert b["termination"] != "coverage" or b["final_coverage"] == 1.0
    assert b["final_coverage"] > a["final_coverage"] and b["steps"] > a["steps"]
    out = tmp_path / "ev"
    assert run_tasks([full], out, workers=1) == 1
    with pytest.raises(ValueError, match="coverage goal 1, not the default"):
        run_tasks([default], out, workers=1)
    with pytest.raises(ValueError, match=r"coverage_goal must be None or a number in \(0, 1\]"):
        make_tasks(["greedy-dist"], scene, coverage_goal=0)
