"""The study's options: spec.json round trips, bad values, tiny runs, the success curriculum,
behaviour cloning, and a model with every observation option loading in a fresh process.

Options of :class:`~cso_tutorial.navigation.study.RunSpec` (all off by default): procedural
layouts, potential-based shaping, the success-rate curriculum, the previous action and the
(cos, sin) bearing in the observation, a frame stack, ``VecNormalize``, a behaviour-cloning warm
start, and SAC beside PPO and A2C. Training runs here are a few hundred steps: they check the
wiring, not learning.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import cso_tutorial.navigation as nav
from cso_tutorial.cli import main
from cso_tutorial.navigation import run_eval, study
from cso_tutorial.navigation.callbacks import (
    GoalCurriculum,
    SuccessCurriculum,
    SuccessRateCurriculum,
)
from cso_tutorial.navigation.observations import NavObservation, ObservationOptions
from cso_tutorial.navigation.policy import read_normalisation
from cso_tutorial.navigation.study import (
    ALGO_CONFIGS,
    CONFIGS,
    RunSpec,
    base_envs,
    load_model,
    make_vec_env,
    train_run,
    vec_normalize,
)
from cso_tutorial.navigation.warmstart import (
    action_mse,
    behaviour_clone,
    gap_follower_demonstrations,
)

QUIET = {"log": lambda *_: None}
#: One non-default value per option (each must change the run's folder name).
OPTIONS = {
    "curriculum": "success",
    "layouts": "procedural",
    "episodes_per_layout": 3,
    "shaping_weight": 0.5,
    "shaping_anneal_steps": 10_000,
    "prev_action": True,
    "goal_bearing": "cos_sin",
    "lidar": "log",
    "guide": "map",
    "frame_stack": 3,
    "normalize": True,
    "bc_episodes": 20,
    "bc_epochs": 4,
    "bc_expert": "geodesic",
    "dagger_rounds": 2,
}
NEEDS = {  # options that only make sense with another one
    "episodes_per_layout": {"layouts": "procedural"},
    "shaping_anneal_steps": {"shaping_weight": 0.5},
    "bc_epochs": {"bc_episodes": 20},
    "bc_expert": {"bc_episodes": 20},
    "dagger_rounds": {"bc_episodes": 20},
}


def spec_with(**kwargs) -> RunSpec:
    return RunSpec(**({"env": "complex", "config": "ppo_default"} | kwargs))


@pytest.mark.parametrize("option", list(OPTIONS))
def test_each_option_round_trips_through_spec_json_and_names_the_run(option):
    base = spec_with(**NEEDS.get(option, {}))
    spec = spec_with(**NEEDS.get(option, {}), **{option: OPTIONS[option]})
    again = RunSpec.from_json(json.loads(json.dumps(dataclasses.asdict(spec))))
    assert again == spec and getattr(again, option) == OPTIONS[option]
    assert spec.name != base.name  # runs with and without the option never share a folder


def test_every_option_together_round_trips_and_old_specs_still_load():
    spec = spec_with(config="sac", **OPTIONS)
    assert RunSpec.from_json(json.loads(json.dumps(dataclasses.asdict(spec)))) == spec
    assert spec.name == (
        "complex_sparse_sac_curriculum-success_procedural-epl3_pbs0.5-anneal10000_prevact_cossin"
        "_loglidar_mapguide_stack3_vecnorm_bc20-e4-geo-dagger2_s0"
    )
    # a spec.json written before the options existed: their defaults, the name it had
    old = {"env": "complex", "config": "ppo_anneal", "reward": "shaped", "seed": 0}
    old |= {"timesteps": 2_000_000, "n_envs": 2, "curriculum": True, "eval_episodes": 100}
    old |= {"log_every": 5000, "checkpoint_every": 50_000, "select_every": 100_000}
    old |= {"select_episodes": 50, "extra": {}}
    assert RunSpec.from_json(old).name == "complex_shaped_ppo_anneal_curriculum_s0"
    assert RunSpec(env="complex", config="ppo_default", curriculum="steps").curriculum is True


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"curriculum": "fast"}, r"curriculum must be one of \(False, True, 'steps', 'success'\)"),
        ({"layouts": "random"}, r"layouts must be one of \('fixed', 'procedural'\)"),
        ({"env": "simple", "layouts": "procedural"}, "layouts='procedural' applies to"),
        ({"episodes_per_layout": 0}, "episodes_per_layout must be an int >= 1"),
        ({"episodes_per_layout": 2}, "episodes_per_layout > 1 needs layouts='procedural'"),
        ({"shaping_weight": -0.1}, "shaping_weight must be a finite number >= 0"),
        ({"shaping_weight": float("inf")}, "shaping_weight must be a finite number >= 0"),
        ({"shaping_weight": 1.0, "reward": "shaped"}, "reward must be 'sparse'"),
        ({"shaping_weight": 1.0, "shaping_anneal_steps": 0}, "shaping_anneal_steps must be"),
        ({"shaping_anneal_steps": 100}, "shaping_anneal_steps needs shaping_weight > 0"),
        ({"prev_action": "yes"}, "prev_action must be True or False"),
        ({"goal_bearing": "degrees"}, r"goal_bearing must be one of \('angle', 'cos_sin'\)"),
        ({"frame_stack": 0}, r"frame_stack must be an int in \[1, 8\]"),
        ({"frame_stack": 9}, r"frame_stack must be an int in \[1, 8\]"),
        ({"normalize": 1}, "normalize must be True or False"),
        ({"bc_episodes": -1}, "bc_episodes must be an int >= 0"),
        ({"bc_epochs": 0}, "bc_epochs must be an int >= 1"),
        ({"lidar": "sqrt"}, r"lidar must be one of \('linear', 'log'\)"),
        ({"env": "simple", "lidar": "log"}, "lidar='log' applies to env='complex' only"),
        ({"guide": "oracle"}, r"guide must be one of \('none', 'map', 'map_route'\), got 'oracle'"),
        ({"update_threads": 0}, r"update_threads must be an int in \[1, 4\], got 0"),
        ({"update_threads": 2.0}, r"update_threads must be an int in \[1, 4\], got 2.0"),
        ({"env": "simple", "guide": "map"}, "guide='map' applies to env='complex' only"),
        ({"bc_episodes": 5, "bc_expert": "oracle"}, r"bc_expert must be one of \('gap', 'geo"),
        ({"bc_expert": "geodesic"}, "bc_expert and dagger_rounds need bc_episodes > 0"),
        ({"dagger_rounds": 2}, "bc_expert and dagger_rounds need bc_episodes > 0"),
        ({"bc_episodes": 5, "dagger_rounds": -1}, "dagger_rounds must be an int >= 0"),
        (
            {"env": "simple", "bc_episodes": 5, "bc_expert": "geodesic"},
            "bc_expert='geodesic' needs env='complex'",
        ),
        ({"n_envs": 65}, r"n_envs must be in \[1, 64\]"),
        ({"config": "td3"}, "config must be one of .*'sac'"),
    ],
)
def test_bad_option_values_raise_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        spec_with(**kwargs)


def test_sac_is_a_study_configuration_beside_the_papers_ones():
    algo, kwargs = ALGO_CONFIGS["sac"]
    assert algo == "SAC" and kwargs["ent_coef"] == "auto" and kwargs["gradient_steps"] == -1
    algo, batched = ALGO_CONFIGS["sac_batched"]  # the same, 4 gradient steps per vector step
    assert algo == "SAC" and batched == kwargs | {"gradient_steps": 4}
    assert "sac" not in CONFIGS  # CONFIGS stays the paper's PPO/A2C comparison (notebook 11)
    assert set(CONFIGS) < set(ALGO_CONFIGS)


def test_the_study_command_checks_every_run_before_training(tmp_path, capsys):
    out = tmp_path / "study"
    argv = ["study", "--env", "complex", "--algos", "ppo_default", "--timesteps", "64"]
    assert main([*argv, "--frame-stack", "0", "--out", str(out), "--no-progress"]) == 2
    assert "frame_stack must be an int in [1, 8], got 0" in capsys.readouterr().err
    assert main([*argv, "--shaping-weight", "1", "--reward", "shaped", "--out", str(out)]) == 2
    assert "reward must be 'sparse'" in capsys.readouterr().err
    # simple and complex in one call: the complex-only options are left off the simple runs,
    # and a run that cannot be made fails before the first one trains
    argv = ["study", "--env", "simple", "complex", "--algos", "sac", "--layouts", "procedural"]
    assert main([*argv, "--episodes-per-layout", "0", "--out", str(out)]) == 2
    assert "episodes_per_layout must be an int >= 1" in capsys.readouterr().err
    assert not out.exists()  # nothing was written


def test_run_command_records_the_options_and_reparses_to_the_same_spec(tmp_path):
    from cso_tutorial.cli import build_parser, subparsers_of
    from cso_tutorial.commands.provenance import command_line
    from cso_tutorial.commands.study import run_command, study_specs

    spec = spec_with(config="sac", seed=1, **OPTIONS)
    line = run_command(dataclasses.asdict(spec), tmp_path)
    assert "--curriculum success" in line and "--prev-action" in line and "--normalize" in line
    parser = build_parser()
    args = parser.parse_args(shlex.split(line)[3:])
    (again,) = [s for s in study_specs(args) if s.seed == spec.seed]
    assert again == spec
    plain = spec_with(curriculum=True)
    line = run_command(dataclasses.asdict(plain), tmp_path)
    assert line.split().count("--curriculum") == 1 and "--layouts" not in line
    args = parser.parse_args(shlex.split(line)[3:])
    assert study_specs(args) == [plain]
    # the canonical command line of a parsed call (provenance) reparses to the same options
    args.subparser = subparsers_of(parser)["study"]
    canonical = command_line(args)
    assert "--curriculum --eval-episodes" in canonical
    assert study_specs(parser.parse_args(shlex.split(canonical)[3:])) == [plain]
    args = parser.parse_args(["study", "--curriculum", "success", "--env", "complex"])
    args.subparser = subparsers_of(parser)["study"]
    assert "--curriculum success" in command_line(args)


def test_the_observation_options_transform_the_raw_observation():
    options = ObservationOptions(prev_action=True, goal_bearing="cos_sin")
    env = NavObservation(nav.ShortRangeNavEnv(), options)
    raw = nav.ShortRangeNavEnv()
    obs, _ = env.reset(seed=4)
    obs_raw, _ = raw.reset(seed=4)
    assert obs.shape == (66,) and env.observation_space.contains(obs)
    theta = float(obs_raw[1]) * np.pi
    np.testing.assert_allclose(obs[1:3], [np.cos(theta), np.sin(theta)], atol=1e-6)
    np.testing.assert_array_equal(obs[3:64], obs_raw[2:])
    assert obs[0] == obs_raw[0] and (obs[64:] == 0).all()  # no action yet
    action = np.array([1.7, -0.25], dtype=np.float32)
    obs, *_ = env.step(action)
    np.testing.assert_array_equal(obs[64:], [1.0, -0.25])  # clipped, as the env drives it
    assert ObservationOptions().identity and ObservationOptions().size(63) == 63
    assert options.size(63) == 66 and options.size(2) == 5


def test_the_log_lidar_option_takes_the_log_of_the_ranges_in_metres():
    options = ObservationOptions(goal_bearing="cos_sin", lidar="log")
    env = NavObservation(nav.ShortRangeNavEnv(), options)
    raw = nav.ShortRangeNavEnv()
    obs, _ = env.reset(seed=4)
    obs_raw, _ = raw.reset(seed=4)
    assert obs.shape == (64,) and env.observation_space.contains(obs)
    np.testing.assert_allclose(obs[3:], np.log(obs_raw[2:] * 10.0), rtol=1e-6)
    assert obs[0] == obs_raw[0]
    space = env.observation_space
    np.testing.assert_allclose(space.low[3:], np.log(0.08), rtol=1e-6)
    np.testing.assert_allclose(space.high[3:], np.log(10.0), rtol=1e-6)
    # only the lidar entries change: the simplified env's two goal entries pass untouched
    assert ObservationOptions(lidar="log").transform(np.array([0.3, -0.5]), None).tolist() == [
        pytest.approx(0.3),
        -0.5,
    ]
    # the card keeps the key only when it is not the default, and reads it back
    assert "lidar" not in ObservationOptions().to_dict()
    assert ObservationOptions.from_dict(options.to_dict()) == options
    with pytest.raises(ValueError, match=r"card: lidar must be one of \('linear', 'log'\)"):
        ObservationOptions.from_dict({"prev_action": False, "lidar": "sqrt"}, where="card")


def test_procedural_layouts_and_shaping_reach_the_training_envs():
    spec = spec_with(
        layouts="procedural",
        episodes_per_layout=2,
        n_envs=4,
        shaping_weight=0.3,
        shaping_anneal_steps=1000,
        frame_stack=2,
        normalize=True,
        prev_action=True,
    )
    venv = make_vec_env(spec)
    envs = base_envs(venv)
    assert len(envs) == 4 and vec_normalize(venv) is not None
    for env in envs:
        assert env.layout_split == "train" and env.episodes_per_layout == 2
        assert env.shaping.weight == 0.3 and env.shaping.anneal_steps == 250  # 1000 over 4 envs
        assert env.shaping.gamma == spec.gamma == 0.99
    assert venv.observation_space.shape == (2 * 65,)
    assert study.env_options(spec, "validation") == {
        "reward_mode": "sparse",
        "layout_split": "validation",
    }
    assert study.env_options(spec, "test")["layout_split"] == "test"
    assert study.env_options(spec_with(), "test") == {"reward_mode": "sparse"}  # fixed pool
    venv.close()


@pytest.mark.parametrize("kind", ["steps", "success"])
def test_the_curricula_reach_the_base_envs_through_every_wrapper(kind):
    # VecEnv.set_attr sets the Monitor's attribute only under gymnasium 1.x: the curricula go
    # through env_method, which reaches ShortRangeNavEnv.set_goal_distance
    spec = spec_with(curriculum=True, prev_action=True, frame_stack=2, normalize=True)
    venv = make_vec_env(spec)
    model = _StubModel(venv)
    if kind == "steps":
        cb = GoalCurriculum(300, study.CURRICULUM)
        model.num_timesteps = 150  # the middle phase
    else:
        cb = SuccessRateCurriculum(SuccessCurriculum([(1.0, 2.0), (1.0, 5.0)], level=1))
    cb.init_callback(model)
    cb.on_training_start({"infos": []}, {})
    cb.on_step()
    want = (1.0, 6.0) if kind == "steps" else (1.0, 5.0)
    assert [env.goal_distance for env in base_envs(venv)] == [want] * 2
    venv.close()


class _StubModel:
    """What an SB3 callback reads of its model: the env, the step count, a logger."""

    def __init__(self, venv=None) -> None:
        self.venv, self.num_timesteps, self.logger = venv, 0, None

    def get_env(self):
        return self.venv


class _RecordingVecEnv:
    def __init__(self) -> None:
        self.calls: list = []

    def env_method(self, name, *args, **kwargs):
        self.calls.append((name, args))


def test_the_success_curriculum_moves_up_and_down_on_a_scripted_sequence():
    levels = [(1.0, 3.0), (1.0, 6.0), (1.0, 10.0)]
    rule = SuccessCurriculum(levels, up=0.9, down=0.5, window=10)
    changes = [rule.record(s) for s in [True] * 9]  # window not full yet: no decision
    assert changes == [0] * 9 and rule.level == 0
    assert rule.record(False) == 1 and rule.level == 1  # 9 / 10 = 0.9: up, window emptied
    assert rule.goal_distance == (1.0, 6.0) and len(rule.recent) == 0
    assert [rule.record(s) for s in [True, False] * 3 + [True] * 4] == [0] * 10  # 0.7: stays
    assert rule.record(False) == 0 and rule.level == 1  # the window slides: 0.6
    assert [rule.record(False) for _ in range(3)] == [0, -1, 0]  # 0.6, then 0.5: down
    assert rule.level == 0 and rule.goal_distance == (1.0, 3.0)
    for _ in range(30):  # at the bottom, failures keep it there
        assert rule.record(False) == 0
    for _ in range(20):
        rule.record(True)
    assert rule.level == 2
    for _ in range(30):  # at the top, successes keep it there
        assert rule.record(True) == 0
    with pytest.raises(ValueError, match="down < up"):
        SuccessCurriculum(levels, up=0.5, down=0.5)
    with pytest.raises(ValueError, match="level"):
        SuccessCurriculum(levels, level=3)


def test_the_success_curriculum_callback_moves_the_envs_and_logs(tmp_path):
    venv = _RecordingVecEnv()
    model = _StubModel(venv)
    rule = SuccessCurriculum([(1.0, 3.0), (1.0, 6.0)], up=0.75, down=0.25, window=4)
    cb = SuccessRateCurriculum(rule, tmp_path / "curriculum.csv")
    cb.init_callback(model)
    cb.on_training_start({}, {})
    assert venv.calls == [("set_goal_distance", ((1.0, 3.0),))]
    script = [True, True, False, True, False, False, False, False]  # 3/4 up, then 0/4 down
    for t, success in enumerate(script, start=1):
        model.num_timesteps = 10 * t
        running = {"is_success": False}  # a step that ends no episode counts for nothing
        cb.locals = {"infos": [{"episode": {"r": 0.0}, "is_success": success}, running]}
        cb.on_step()
    assert [args[0] for _, args in venv.calls] == [(1.0, 3.0), (1.0, 6.0), (1.0, 3.0)]
    rows = (tmp_path / "curriculum.csv").read_text().splitlines()
    assert rows == [
        "timesteps,episodes,level,min_m,max_m",
        "0,0,0,1.0,3.0",
        "40,4,1,1.0,6.0",
        "80,8,0,1.0,3.0",
    ]


def test_a_tiny_ppo_run_with_the_on_policy_options(tmp_path, monkeypatch):
    splits = []
    evaluate_model = study.evaluate_model

    def recording(*args, **kwargs):
        splits.append((kwargs.get("layout_split"), kwargs.get("layout_seed", 0)))
        return evaluate_model(*args, **kwargs)

    # every evaluation of a run goes through run_eval's evaluate_model (the study re-exports it)
    monkeypatch.setattr(run_eval, "evaluate_model", recording)
    spec = spec_with(
        timesteps=256,
        eval_episodes=2,
        log_every=128,
        checkpoint_every=128,
        select_every=128,
        select_episodes=2,
        layouts="procedural",
        shaping_weight=0.5,
        shaping_anneal_steps=200,
        curriculum="success",
        goal_bearing="cos_sin",
        bc_episodes=2,
        bc_epochs=3,
        extra={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    )
    report = train_run(spec, tmp_path, **QUIET)
    run = tmp_path / spec.name
    assert report["timesteps"] == 256 and report["eval_layouts"] == "test split"
    assert RunSpec.from_json(json.loads((run / "spec.json").read_text())) == spec
    assert {"eval", "eval_heldout_layouts", "best_eval"} <= set(report)
    assert ("validation", 0) in splits and ("test", 0) in splits and (None, 1000) in splits
    assert all(split != "train" for split, _ in splits)
    bc = json.loads((run / "bc.json").read_text())
    assert bc["episodes"] == 2 and bc["mse_after"] < bc["mse_before"]
    assert (run / "curriculum.csv").read_text().splitlines()[1] == "0,0,0,1.0,3.0"
    assert json.loads((run / "state.json").read_text())["curriculum_level"] == 0
    card = json.loads((run / "model.policy.json").read_text())
    assert card["observation"] == {"prev_action": False, "goal_bearing": "cos_sin"}
    assert nav.load_policy(run / "best_model.zip").observation.goal_bearing == "cos_sin"


def test_a_tiny_sac_run_resumes_its_normalisation_buffer_clock_and_curriculum(tmp_path):
    spec = spec_with(
        config="sac",
        timesteps=120,
        eval_episodes=1,
        log_every=60,
        checkpoint_every=60,
        curriculum="success",
        shaping_weight=0.2,
        shaping_anneal_steps=1000,
        normalize=True,
        frame_stack=2,
        prev_action=True,
        extra={"learning_starts": 40, "buffer_size": 500, "batch_size": 16},
    )
    train_run(spec, tmp_path, **QUIET)
    run = tmp_path / spec.name
    state = json.loads((run / "state.json").read_text())
    state["curriculum_level"] = 1  # as if it had moved up
    (run / "state.json").write_text(json.dumps(state))
    stats = json.loads((run / "model.vecnormalize.json").read_text())
    venv = make_vec_env(spec)
    model = study.resume_model(spec, run, venv, 120)
    norm = vec_normalize(venv)
    np.testing.assert_array_equal(norm.obs_rms.mean, stats["mean"])
    assert norm.obs_rms.count == stats["count"] and len(stats["mean"]) == 2 * 65
    assert model.replay_buffer.pos == 60 and model.replay_buffer.observations[:60].any()
    assert [env.total_steps for env in base_envs(venv)] == [60, 60]
    assert type(model).__name__ == "SAC"
    venv.close()
    spec.timesteps = 160
    report = train_run(spec, tmp_path, resume=True, **QUIET)
    assert report["timesteps"] == 160
    rows = (run / "curriculum.csv").read_text().splitlines()
    assert rows[-1].split(",")[2:] == ["1", "1.0", "6.0"]  # the resumed level, applied
    assert json.loads((run / "state.json").read_text())["curriculum_level"] == 1


@pytest.mark.parametrize("config", ["ppo_default", "sac"])
def test_behaviour_cloning_fits_the_gap_followers_actions(config):
    spec = spec_with(config=config, prev_action=True, frame_stack=2)
    venv = make_vec_env(spec)
    model = study.build_model(spec, venv)
    pipeline = nav.LoadedPolicy(model, "m.zip", 2, None, observation=spec.observation)
    make = lambda: study.make_env(spec, observe=False)  # noqa: E731
    train = gap_follower_demonstrations(make, pipeline, 3, seed0=10)
    held_out = gap_follower_demonstrations(make, pipeline, 2, seed0=50)
    assert train.inputs.shape[1] == 2 * 65 and len(train.inputs) == len(train.actions) > 50
    # the previous-action entries of the newest frame are the follower's last action
    np.testing.assert_array_equal(train.inputs[1:4, -2:], train.actions[:3])
    before = action_mse(model, held_out.inputs, held_out.actions)
    fit = behaviour_clone(model, train.inputs, train.actions, epochs=30, seed=0)
    assert fit["mse_after"] < 0.5 * fit["mse_before"]  # on its own rollouts
    assert action_mse(model, held_out.inputs, held_out.actions) < 0.8 * before  # and others
    venv.close()


def test_the_geodesic_expert_reaches_goals_the_gap_follower_misses():
    env = nav.ShortRangeNavEnv(layout_split="validation")
    seeds = range(study.VALID_SEED0, study.VALID_SEED0 + 20)
    expert = [nav.run_episode(env, nav.GeodesicExpert(env), s) for s in seeds]
    follower = [nav.run_episode(env, nav.GapFollower(), s) for s in seeds]
    assert sum(r.success for r in expert) > sum(r.success for r in follower)
    # its steering point lies on the way down the geodesic field, carrot metres away
    env.reset(seed=study.VALID_SEED0)
    teacher = nav.GeodesicExpert(env, carrot=0.8)
    x, y, _ = env.world.pose
    px, py = teacher.steering_point(x, y)
    field = env.geodesic_potential()
    assert np.hypot(px - x, py - y) >= 0.8 - 1e-9 and field(px, py) > field(x, y)
    with pytest.raises(ValueError, match="needs the complex env"):
        nav.GeodesicExpert(nav.ShortRangeNavSimpleEnv())
    with pytest.raises(ValueError, match="carrot must be > 0"):
        nav.GeodesicExpert(env, carrot=0.0)


def test_dagger_rounds_let_the_student_drive_and_the_expert_label(tmp_path):
    spec = spec_with(
        timesteps=64,
        eval_episodes=1,
        log_every=64,
        layouts="procedural",
        lidar="log",
        normalize=True,
        bc_episodes=2,
        bc_epochs=2,
        bc_expert="geodesic",
        dagger_rounds=2,
        extra={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    )
    train_run(spec, tmp_path, **QUIET)
    bc = json.loads((tmp_path / spec.name / "bc.json").read_text())
    rounds = bc["rounds"]
    assert [r["driver"] for r in rounds] == ["expert", "student", "student"]
    assert bc["expert_success_rate"] == rounds[0]["success_rate"]
    # each fit is on every label so far: the sample counts grow by each round's episodes
    assert rounds[0]["samples"] < rounds[1]["samples"] < rounds[2]["samples"] == bc["samples"]
    assert bc["env_steps"] == bc["samples"]
    again = tmp_path / "again"
    train_run(spec, again, **QUIET)  # seeded: the same rounds, bit for bit
    assert json.loads((again / spec.name / "bc.json").read_text()) == bc


ACT_IN_A_FRESH_PROCESS = """
import json, sys
import cso_tutorial.navigation as nav
policy = nav.load_policy(sys.argv[1])
env = nav.ShortRangeNavEnv()
obs, _ = env.reset(seed=int(sys.argv[2]))
policy.reset()
actions, ends = [], 0
for _ in range(int(sys.argv[3])):
    action = policy.act(obs)
    actions.append(action.tolist())
    obs, _, terminated, truncated, _ = env.step(action)
    if terminated or truncated:
        ends += 1
        obs, _ = env.reset()
        policy.reset()
print(json.dumps({"actions": actions, "ends": ends, "stack": policy.frame_stack}))
"""


def test_a_model_with_every_observation_option_acts_on_raw_observations_in_a_new_process(
    tmp_path,
):
    spec = spec_with(
        timesteps=256,
        eval_episodes=1,
        log_every=128,
        prev_action=True,
        goal_bearing="cos_sin",
        lidar="log",
        frame_stack=3,
        normalize=True,
        extra={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    )
    train_run(spec, tmp_path, **QUIET)
    zip_path = tmp_path / spec.name / "model.zip"
    # shipped as nav-ship-model does: the zip with its card and statistics, renamed
    shipped = tmp_path / "shipped" / "nav.zip"
    card = study.ship_best_model(tmp_path, shipped, check_episodes=2)
    assert card["checkpoint"] == "model.zip" and card["options"] == {
        "prev_action": True,
        "goal_bearing": "cos_sin",
        "lidar": "log",
        "frame_stack": 3,
        "normalize": True,
    }
    assert sorted(f.name for f in shipped.parent.iterdir()) == [
        "nav.json",
        "nav.policy.json",
        "nav.vecnormalize.json",
        "nav.zip",
    ]
    seed, steps = 7, 120
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(ACT_IN_A_FRESH_PROCESS), str(shipped)]
        + [str(seed), str(steps)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["stack"] == 3
    # the oracle: SB3's own predict behind the training wrappers, statistics frozen
    venv = make_vec_env(dataclasses.replace(spec, n_envs=1))
    norm = vec_normalize(venv)
    stats = read_normalisation(zip_path.with_name("model.vecnormalize.json"))
    norm.obs_rms.mean, norm.obs_rms.var, norm.obs_rms.count = stats.mean, stats.var, stats.count
    norm.training = False
    model = load_model(zip_path)
    venv.seed(seed)
    obs = venv.reset()
    want, ends = [], 0
    for _ in range(steps):
        action, _ = model.predict(obs, deterministic=True)
        want.append(action[0].tolist())
        obs, _, done_, _ = venv.step(action)
        ends += int(done_[0])
    assert got["actions"] == want and got["ends"] == ends
    assert len({tuple(a) for a in want}) > 10  # the actions do vary
    venv.close()


def test_update_threads_name_the_run_and_switch_torch_between_rollouts_and_updates():
    import torch

    from cso_tutorial.navigation.callbacks import UpdateThreads

    spec = RunSpec(env="complex", config="ppo_batched", update_threads=2)
    assert spec.name.endswith("_upd2_s0")
    assert "upd" not in RunSpec(env="complex", config="ppo_batched").name
    before = torch.get_num_threads()
    try:
        cb = UpdateThreads(2)
        cb.on_rollout_end()
        assert torch.get_num_threads() == 2  # the update that follows a rollout
        cb.on_rollout_start()
        assert torch.get_num_threads() == 1  # the rollout
        cb.on_rollout_end()
        cb.on_training_end()
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
