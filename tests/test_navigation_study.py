"""The PPO vs A2C study machinery: configs, curves, checkpoints, resume, eval, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cso_tutorial.cli import main
from cso_tutorial.navigation.report import eval_table, read_curve
from cso_tutorial.navigation.study import CONFIGS, RunSpec, load_model, train_run


def test_configs_hold_the_seed_table_and_sb3_defaults():
    algo, table1 = CONFIGS["ppo_table1"]
    assert algo == "PPO"
    assert table1["learning_rate"] == 1.177e-4 and table1["n_steps"] == 2279
    assert table1["gamma"] == 0.9880615 and table1["clip_range"] == 0.1482
    assert table1["gae_lambda"] == 0.9435888 and table1["ent_coef"] == 9.68e-5
    assert table1["vf_coef"] == 0.6330533
    assert CONFIGS["ppo_default"] == ("PPO", {}) and CONFIGS["a2c_default"] == ("A2C", {})
    assert CONFIGS["a2c_tuned"][1]["n_steps"] > 5


def test_the_batched_ppo_is_asked_for_by_name_and_builds_its_minibatches():
    from cso_tutorial.navigation.study import DEFAULT_CONFIGS, build_model, make_vec_env

    assert "ppo_batched" in CONFIGS and "ppo_batched" not in DEFAULT_CONFIGS
    assert set(DEFAULT_CONFIGS) == set(CONFIGS) - {"ppo_batched", "ppo_wide", "a2c_batched"}
    spec = RunSpec(env="simple", config="ppo_batched", n_envs=2)
    env = make_vec_env(spec)
    try:
        model = build_model(spec, env)
        assert (model.n_steps, model.batch_size) == (512, 1024)
        assert model.learning_rate(1.0) == 3e-4 and model.learning_rate(0.0) == 0.0  # annealed
        # ppo_wide: the same batches, [256, 256] networks, initial action std exp(-1)
        wide = build_model(RunSpec(env="simple", config="ppo_wide", n_envs=2), env)
        assert (wide.n_steps, wide.batch_size) == (512, 1024)
        assert [
            m.out_features
            for m in wide.policy.mlp_extractor.policy_net
            if hasattr(m, "out_features")
        ] == [256, 256]
        assert float(wide.policy.log_std.detach()[0]) == -1.0
    finally:
        env.close()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"env": "maze", "config": "ppo_default"}, "env"),
        ({"env": "simple", "config": "dqn"}, "config"),
        ({"env": "simple", "config": "ppo_default", "reward": "dense"}, "reward"),
        ({"env": "simple", "config": "ppo_default", "curriculum": True}, "curriculum"),
    ],
)
def test_bad_run_specs_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RunSpec(**kwargs)


def test_train_log_checkpoint_resume_and_evaluate(tmp_path):
    spec = RunSpec(
        env="simple",
        config="a2c_default",
        timesteps=400,
        n_envs=2,
        eval_episodes=4,
        log_every=100,
        checkpoint_every=200,
    )
    first = train_run(spec, tmp_path, log=lambda *_: None)
    run = tmp_path / spec.name
    assert first["timesteps"] == 400
    assert {"success_rate", "collision_rate", "timeout_rate", "path_ratio"} <= set(first["eval"])
    assert json.loads((run / "state.json").read_text())["timesteps"] == 400
    curve = read_curve(run / "curve.csv")
    assert set(curve) == {
        "timesteps",
        "episodes",
        "mean_reward",
        "mean_length",
        "success_rate",
        "wall_s",
    }
    spec.timesteps = 700
    second = train_run(spec, tmp_path, resume=True, log=lambda *_: None)
    assert second["timesteps"] == 700
    steps = read_curve(run / "curve.csv")["timesteps"]
    assert list(steps) == sorted(set(steps)) and steps[-1] == 700  # appended, no repeats
    model = load_model(run / "model.zip")
    assert type(model).__name__ == "A2C" and model.num_timesteps == 700
    assert spec.name in eval_table(tmp_path)


def test_best_checkpoint_selection_and_linear_learning_rate(tmp_path):
    spec = RunSpec(
        env="simple",
        config="ppo_anneal",
        timesteps=64,
        n_envs=1,
        eval_episodes=2,
        log_every=32,
        select_every=32,
        select_episodes=2,
        extra={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    )
    report = train_run(spec, tmp_path, log=lambda *_: None)
    run = tmp_path / spec.name
    assert (run / "best_model.zip").exists() and report["best"]["timesteps"] in (32, 64)
    assert {"best_eval", "best_eval_stochastic"} <= set(report)
    assert load_model(run / "model.zip").lr_schedule(0.5) == pytest.approx(1.5e-4)


def test_study_command_writes_table_and_figures(tmp_path):
    code = main(
        [
            "study",
            "--env",
            "complex",
            "--algos",
            "a2c_tuned",
            "--timesteps",
            "256",
            "--eval-episodes",
            "2",
            "--log-every",
            "128",
            "--reward",
            "shaped",
            "--curriculum",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert code == 0
    run = tmp_path / "complex_shaped_a2c_tuned_curriculum_s0"
    report = json.loads((run / "eval.json").read_text())
    assert report["eval"]["episodes"] == 2 and "eval_heldout_layouts" in report
    assert (tmp_path / "results.md").exists() and (tmp_path / "curves_complex.png").exists()
    assert "study" in (tmp_path / "commands.txt").read_text()


def test_load_model_names_a_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.zip"):
        load_model(tmp_path / "nothing.zip")


def test_baseline_command_writes_rates(tmp_path):
    out = tmp_path / "baseline.json"
    assert main(["nav-baseline", "--env", "simple", "--episodes", "3", "--out", str(out)]) == 0
    rates = json.loads(out.read_text())
    assert rates["simple"]["success_rate"] == 1.0 and rates["simple"]["episodes"] == 3


def test_baseline_command_writes_the_test_split_episodes_the_protocol_pairs(tmp_path):
    import csv

    out = tmp_path / "baseline.json"
    assert main(["nav-baseline", "--env", "complex", "--episodes", "2", "--out", str(out)]) == 0
    rates = json.loads(out.read_text())
    assert {"complex", "complex_heldout_layouts", "complex_test_split"} <= set(rates)
    assert rates["test_split_episodes"] == "baseline_test_episodes.csv"
    with (tmp_path / "baseline_test_episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["seed"]) for r in rows] == [1_000_000, 1_000_001]
    assert (
        sum(r["success"] == "True" for r in rows) / 2 == rates["complex_test_split"]["success_rate"]
    )


def test_path_ratio_counts_from_the_goal_radius():
    from cso_tutorial.navigation.envs import GOAL_RADIUS
    from cso_tutorial.navigation.evaluate import EpisodeResult

    ep = EpisodeResult(0, True, False, False, False, 50, 1.0, 6.0 - GOAL_RADIUS, 6.0)
    assert ep.path_ratio == 1.0  # a straight drive to the goal's edge
    assert np.isnan(EpisodeResult(0, False, True, False, False, 5, -1.0, 1.0, 6.0).path_ratio)


class _Still:
    """Never moves: every episode times out."""

    def predict(self, obs, deterministic=True):
        return np.zeros(2, dtype=np.float32), None


def test_the_checkpoint_is_chosen_on_validation_episodes_only():
    from cso_tutorial.navigation.baseline import GapFollower
    from cso_tutorial.navigation.study import select_on_validation

    spec = RunSpec(env="complex", config="ppo_default", layouts="procedural")
    one = select_on_validation({"model.zip": _Still()}, spec, 2)
    assert one == {"chosen": "model.zip", "episodes": 2, "validation_success": {"model.zip": 0.0}}
    picked = select_on_validation({"model.zip": _Still(), "best_model.zip": GapFollower()}, spec, 4)
    assert picked["chosen"] == "best_model.zip" and picked["episodes"] == 4
    assert picked["validation_success"]["model.zip"] == 0.0
    assert picked["validation_success"]["best_model.zip"] > 0.0
    tie = select_on_validation({"model.zip": _Still(), "best_model.zip": _Still()}, spec, 2)
    assert tie["chosen"] == "model.zip"  # a tie keeps the final model
    with pytest.raises(ValueError, match="start with 'model.zip'"):
        select_on_validation({"best_model.zip": _Still()}, spec)


def test_the_shaping_discount_is_an_option_of_its_own():
    from cso_tutorial.navigation.study import env_options, make_env

    base = {"env": "complex", "config": "ppo_default", "shaping_weight": 1.0}
    spec = RunSpec(**base, shaping_gamma=1.0)
    assert "_pbs1-g1_" in spec.name and "_pbs1_" in RunSpec(**base).name
    assert env_options(spec)["shaping_gamma"] == 1.0
    assert env_options(RunSpec(**base))["shaping_gamma"] == RunSpec(**base).gamma
    env = make_env(spec)
    assert env.unwrapped.shaping.gamma == 1.0
    env.close()
    for bad in (0.0, 1.5, True):
        with pytest.raises(ValueError, match="shaping_gamma"):
            RunSpec(**base, shaping_gamma=bad)
    with pytest.raises(ValueError, match="shaping_gamma needs shaping_weight"):
        RunSpec(env="complex", config="ppo_default", shaping_gamma=1.0)


def test_validation_in_the_env_workers_is_the_validation_in_one_process():
    import torch

    from cso_tutorial.navigation import study

    spec = study.RunSpec(
        env="complex", config="ppo_batched", n_envs=2, env_workers=2, layouts="procedural",
        guide="map_route", prev_action=True, normalize=True, select_episodes=5, seed=3,
    )  # fmt: skip
    env = study.make_vec_env(spec)
    try:
        model = study.build_model(spec, env)
        rate, state, successes = study.validation_part(model, spec, range(5))  # one process
        torch.manual_seed(123)  # the training's generator, somewhere else
        workers = env.unwrapped
        calls = []
        run = workers.run_in_workers
        workers.run_in_workers = lambda fn, args: calls.append(args) or run(fn, args)
        assert study.validate_model(model, spec) == rate
        assert [[a[2] for a in args] for args in calls] == [[range(0, 3), range(3, 5)]]  # split
        assert torch.equal(torch.get_rng_state(), state)  # left where the last episode left it
        assert len(successes) == 5 and rate == sum(successes) / 5
    finally:
        env.close()


def test_a_resume_with_other_settings_is_refused_naming_the_field(tmp_path):
    from dataclasses import asdict, replace

    from cso_tutorial.navigation.study import check_resume_spec

    spec = RunSpec(env="simple", config="a2c_default", timesteps=400, n_envs=2)
    (tmp_path / spec.name).mkdir()
    (tmp_path / spec.name / "spec.json").write_text(json.dumps(asdict(spec)))
    check_resume_spec(spec, tmp_path)  # the same run resumes
    check_resume_spec(replace(spec, timesteps=800), tmp_path)  # and may train longer
    with pytest.raises(ValueError, match="trained with n_envs = 2, this call asks for 4"):
        check_resume_spec(replace(spec, n_envs=4), tmp_path)
    check_resume_spec(spec, tmp_path / "elsewhere")  # nothing there to compare
