"""The navigation protocol table: seeds pooled per configuration, the checkpoint chosen on
validation, success on unseen layouts, paired against the gap follower's episodes."""

from __future__ import annotations

import csv
import json
import math

import pytest
from scipy import stats

from cso_tutorial.evaluation.nav_protocol import (
    PROTOCOL_COLUMNS,
    SCRIPTED,
    configuration_of,
    protocol_rows,
    protocol_table,
    t_interval,
    write_protocol,
)
from cso_tutorial.navigation.envs import GOAL_RADIUS

EPISODE_FIELDS = ["seed", "success", "collision", "timeout", "out_of_range", "steps", "ret",
                  "path_length", "start_distance", "path_ratio"]  # fmt: skip


def _summary(successes):
    n = len(successes)
    s = sum(successes) / n
    return {
        "episodes": n,
        "success_rate": s,
        "collision_rate": 1 - s,
        "timeout_rate": 0.0,
        "out_of_range_rate": 0.0,
    }


def _episodes(path, successes):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EPISODE_FIELDS)
        w.writeheader()
        for k, ok in enumerate(successes):
            w.writerow(
                {
                    "seed": 1_000_000 + k,
                    "success": ok,
                    "collision": not ok,
                    "timeout": False,
                    "out_of_range": False,
                    "steps": 10,
                    "ret": 1.0 if ok else -1.0,
                    "path_length": 2 * (5.0 - GOAL_RADIUS),
                    "start_distance": 5.0,
                    "path_ratio": "",
                }
            )


def _run(folder, name, spec, final, best=None, chosen="model.zip"):
    d = folder / name
    d.mkdir()
    rep = {"timesteps": 1000, "train_wall_s": 10.0, "eval": _summary(final)}
    rep["eval_stochastic"] = _summary(final)
    rep["eval_heldout_layouts"] = _summary([False] * len(final))
    if best is not None:
        rep["best_eval"] = _summary(best)
        _episodes(d / "best_eval_episodes.csv", best)
    rep["selection"] = {"chosen": chosen}
    (d / "eval.json").write_text(json.dumps(rep))
    (d / "spec.json").write_text(json.dumps(spec))
    _episodes(d / "eval_episodes.csv", final)


PROC = {"env": "complex", "layouts": "procedural"}


@pytest.fixture
def study(tmp_path):
    T, F = True, False
    _run(tmp_path, "complex_sparse_ppo_procedural_s0", PROC, [T, T, F, F])
    _run(tmp_path, "complex_sparse_ppo_procedural_s1", PROC, [T, F, F, F], [T, T, T, F],
         chosen="best_model.zip")  # fmt: skip
    _run(tmp_path, "complex_sparse_ppo_procedural_s2", PROC, [T, T, T, F])
    _run(tmp_path, "complex_shaped_ppo_s0", {"env": "complex", "layouts": "fixed"}, [T, T, T, T])
    base = tmp_path / "baseline_test_episodes.csv"
    _episodes(base, [F, T, F, F])
    return tmp_path, base


def _rows(path):
    return list(csv.DictReader(path.open()))


def test_a_configuration_pools_its_seeds_with_the_validated_checkpoint(study):
    folder, base = study
    rows = {r["configuration"]: r for r in protocol_rows(folder, _rows(base))}
    assert set(rows) == {SCRIPTED[0], "complex_sparse_ppo_procedural", "complex_shaped_ppo"}
    r = rows["complex_sparse_ppo_procedural"]
    assert r["seeds"] == 3 and r["layouts"] == "test split"
    assert r["steps_per_s"] == 100  # 1000 steps in 10 s, every seed
    assert r["chosen"] == "best_model.zip model.zip"
    rates = [0.5, 0.75, 0.75]  # seed 1 counts its best checkpoint, chosen on validation
    half = stats.t.ppf(0.975, 2) * stats.tstd(rates) / math.sqrt(3)
    assert r["success"] == round(sum(rates) / 3, 4)
    assert r["success_low"] == round(sum(rates) / 3 - half, 4)
    assert r["path_ratio"] == 2.0  # path over (start distance - goal radius)
    # per episode: seeds' mean success minus the follower's: (1-0, 1-1, 2/3-0, 0-0)
    assert r["vs_gap_follower"] == round((1 + 0 + 2 / 3 + 0) / 4, 4)
    assert r["vs_low"] <= r["vs_gap_follower"] <= r["vs_high"]
    fixed = rows["complex_shaped_ppo"]
    assert fixed["layouts"] == "held-out pool" and fixed["success"] == 0.0  # unseen layouts
    assert math.isnan(fixed["success_low"]) and math.isnan(fixed["vs_gap_follower"])
    assert list(r) == list(PROTOCOL_COLUMNS)
    assert math.isnan(r["vs_guided_follower"]) and r["verdict_guided"] == ""  # no guided file
    scripted = rows[SCRIPTED[0]]  # the follower's own row: its episodes, nothing trained
    assert scripted["seeds"] == 0 and scripted["success"] == 0.25 and scripted["collision"] == 0.75
    assert scripted["path_ratio"] == 2.0 and list(scripted) == list(PROTOCOL_COLUMNS)


def test_the_guided_follower_is_a_second_paired_reference(study, tmp_path):
    folder, base = study
    guided = tmp_path / "baseline_mapguide_test_episodes.csv"
    _episodes(guided, [True, True, True, False])
    rows = {r["configuration"]: r for r in protocol_rows(folder, _rows(base), _rows(guided))}
    assert list(rows)[:2] == list(SCRIPTED[:2])  # the scripted rows open the table
    r = rows["complex_sparse_ppo_procedural"]
    # seeds' mean success (1, 1, 2/3, 0) minus the guided follower's (1, 1, 1, 0)
    assert r["vs_guided_follower"] == round((0 + 0 - 1 / 3 + 0) / 4, 4)
    assert r["vs_guided_low"] <= r["vs_guided_follower"] <= r["vs_guided_high"]
    assert r["vs_gap_follower"] == round((1 + 0 + 2 / 3 + 0) / 4, 4)  # unchanged
    plain, with_map = rows[SCRIPTED[0]], rows[SCRIPTED[1]]
    assert with_map["success"] == 0.75 and with_map["vs_gap_follower"] == 0.5  # (1, 0, 1, 0)
    assert plain["vs_guided_follower"] == -0.5 and math.isnan(plain["vs_gap_follower"])
    files = write_protocol(folder, base, guided)
    table = files[1].read_text()
    assert f"| {SCRIPTED[1]} | - | - | - | test split | 0.75 |" in table
    assert table.splitlines()[0].count("|") == table.splitlines()[-1].count("|")


def test_the_files_and_the_markdown_table(study):
    folder, base = study
    files = write_protocol(folder, base)
    assert [f.name for f in files] == ["protocol.csv", "protocol.md"]
    table = (folder / "protocol.md").read_text()
    assert "| complex_sparse_ppo_procedural | 3 | 1000 | 100 | test split | 0.67 [" in table
    assert "| complex_shaped_ppo | 1 | 1000 | 100 | held-out pool | 0.00 |" in table
    assert protocol_table([]).count("\n") == 2
    with (folder / "protocol.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 3  # the scripted follower's row and the two runs


def test_seed_suffix_and_t_interval():
    assert configuration_of("complex_sparse_ppo_default_s12") == "complex_sparse_ppo_default"
    m, lo, hi = t_interval([0.5])
    assert m == 0.5 and math.isnan(lo) and math.isnan(hi)
    m, lo, hi = t_interval([1.0, 1.0, 1.0])
    assert (m, lo, hi) == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        t_interval([])


def test_a_route_guided_run_is_paired_with_the_follower_in_its_own_env(study, tmp_path):
    folder, base = study
    T, F = True, False
    route_spec = PROC | {"guide": "map_route"}
    for k, final in enumerate(([T, T, F, T], [T, T, T, T])):
        _run(folder, f"complex_sparse_ppo_procedural_mapguide-route_s{k}", route_spec, final)
    guided, route = tmp_path / "guided.csv", tmp_path / "route.csv"
    _episodes(guided, [T, T, T, T])
    _episodes(route, [T, F, T, T])
    rows = {
        r["configuration"]: r
        for r in protocol_rows(folder, _rows(base), _rows(guided), _rows(route))
    }
    assert list(rows)[:3] == list(SCRIPTED)
    r = rows["complex_sparse_ppo_procedural_mapguide-route"]
    # seeds' mean success (1, 1, 1/2, 1) minus the route follower's (1, 0, 1, 1)
    assert r["vs_guided_follower"] == round((0 + 1 - 1 / 2 + 0) / 4, 4)
    # the runs without that guide keep the map-guided follower as their reference
    plain = rows["complex_sparse_ppo_procedural"]  # (1, 1, 2/3, 0) minus (1, 1, 1, 1)
    assert plain["vs_guided_follower"] == round((0 + 0 - 1 / 3 - 1) / 4, 4)
    scripted = rows[SCRIPTED[2]]
    assert scripted["success"] == 0.75 and scripted["vs_gap_follower"] == 0.5  # (1, -1, 1, 1)
    assert math.isnan(scripted["vs_guided_follower"])
    table = write_protocol(folder, base, guided, route)[1].read_text()
    assert f"| {SCRIPTED[2]} | - | - | - | test split | 0.75 |" in table
