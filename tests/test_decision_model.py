"""The decision-level model: it agrees with the pymunk env, copies what it changes, never
touches the env it was built from, and runs in both sensor regimes."""

from __future__ import annotations

import numpy as np
import pytest

from cso_tutorial.exploration import ExplorationEnv, GreedyInfoPolicy, make_config, run_episode
from cso_tutorial.exploration.decision_model import DecisionModel, KinematicWorld
from cso_tutorial.exploration.scenes import scenes
from cso_tutorial.world import YDLIDAR_X2L, FloorPlan, Lidar

VAL = {s.name: s for s in scenes("val")}


def env_for(name: str, **overrides) -> ExplorationEnv:
    return ExplorationEnv(
        plan=VAL[name].floorplan(),
        config=make_config(**{"sensor": "lidar", "map_channels": False} | overrides),
    )


def model_greedy_episode(model: DecisionModel) -> tuple[np.ndarray, np.ndarray, int]:
    """Greedy-Info in the model to the end: (step, coverage) per local step, decisions."""
    policy = GreedyInfoPolicy()
    obs, info = model.obs(), model.info()
    step, cov, decisions = [model.steps], [model.coverage()], 0
    done = not obs["action_mask"].any()
    while not done:
        obs, _, terminated, truncated, info = model.step(policy.select(obs, info))
        step.extend(info["local_curve"]["step"].tolist())
        cov.extend(info["local_curve"]["coverage"].tolist())
        decisions += 1
        done = terminated or truncated
    return np.asarray(step), np.asarray(cov), decisions


def first_step_at(step: np.ndarray, cov: np.ndarray, level: float) -> int | None:
    hit = np.flatnonzero(cov >= level)
    return int(step[hit[0]]) if hit.size else None


def env_state(env: ExplorationEnv) -> dict:
    """Everything a model could change by mistake, as comparable values."""
    dec = env.decision
    return {
        "log_odds": env.grid.log_odds.copy(),
        "pose": env.world.pose,
        "trajectory": list(env.trajectory),
        "path_nodes": list(env.path_nodes),
        "blacklist": list(env.blacklist),
        "counters": (env.steps, env.global_steps, env.path_m, env.max_steps),
        "decision": (dec.distance_m.copy(), dec.info_bits_m2.copy(), dec.valid.copy()),
        "field_cache": dec.distance_field._full is None,
        "local_goal": env.local.goal_xy,
        "rng": env.np_random.bit_generator.state,
        "plan": env.plan,
    }


def assert_same_state(a: dict, b: dict) -> None:
    np.testing.assert_array_equal(a["log_odds"], b["log_odds"])
    for key in ("pose", "trajectory", "path_nodes", "blacklist", "counters", "field_cache"):
        assert a[key] == b[key], key
    for x, y in zip(a["decision"], b["decision"], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a["local_goal"] == b["local_goal"] and a["rng"] == b["rng"]
    assert a["plan"] is b["plan"]


@pytest.mark.parametrize("name", ["small-203", "middle-204"])
def test_model_replays_the_env_episode_exactly_with_the_env_traversable_map(name):
    """With the env's traversable map at every local step (``refresh_every=1``) the model is
    the env without its contact solver: a seeded Greedy-Info episode takes the same local
    steps, the coverage curve equal to 1e-9."""
    env = env_for(name)
    r = run_episode(env, GreedyInfoPolicy(), seed=0)
    env.reset(seed=0)
    step, cov, decisions = model_greedy_episode(DecisionModel.from_env(env, refresh_every=1))
    assert decisions == len(r.decision_ms)
    np.testing.assert_array_equal(step, r.step)
    np.testing.assert_allclose(cov, r.coverage, atol=1e-9)


@pytest.mark.parametrize("name", ["small-200", "small-203", "middle-200"])
def test_model_and_env_agree_on_a_greedy_info_episode(name):
    """The default model (a traversable map every 5 local steps): seeded Greedy-Info steps to
    90 % and to 95 % within 5 % or 2 local steps (measured: equal to 90 %, within 2 steps to
    95 %), final coverage within 0.02."""
    env = env_for(name)
    r = run_episode(env, GreedyInfoPolicy(), seed=0)
    env.reset(seed=0)
    step, cov, _ = model_greedy_episode(DecisionModel.from_env(env))
    for level in (0.90, 0.95):
        ours, theirs = first_step_at(step, cov, level), r.steps_to(level)
        assert ours is not None and theirs is not None
        assert abs(ours - theirs) <= max(2, 0.05 * theirs), (level, ours, theirs)
    assert abs(cov[-1] - r.final_coverage) <= 0.02


def test_each_decision_agrees_with_the_env():
    """Along the env's own Greedy-Info episode on a middle scene, a model forked at every
    decision executes the same goal: local steps within 1 on average, the same end status for
    90 % of the decisions, coverage gain within 0.005 on average, and the same robot positions
    to 1e-9 m while both drive."""
    env = env_for("middle-200")
    obs, info = env.reset(seed=0)
    policy = GreedyInfoPolicy()
    dn, same, dgain = [], [], []
    done = False
    while not done:
        action = policy.select(obs, info)
        c0 = info["coverage"]
        _, _, _, _, minfo = DecisionModel.from_env(env).step(action)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        dn.append(len(minfo["local_curve"]["step"]) - len(info["local_curve"]["step"]))
        same.append(minfo["goal_status"] == info["goal_status"])
        dgain.append((minfo["coverage"] - c0) - (info["coverage"] - c0))
        ec, mc = info["local_curve"], minfo["local_curve"]
        n = min(len(ec["x"]), len(mc["x"]))
        np.testing.assert_allclose(mc["x"][:n], ec["x"][:n], atol=1e-9)
        np.testing.assert_allclose(mc["y"][:n], ec["y"][:n], atol=1e-9)
    assert len(dn) >= 5
    assert np.mean(np.abs(dn)) <= 1.0
    assert np.mean(same) >= 0.9
    assert np.mean(np.abs(dgain)) <= 0.005


def test_model_reads_the_env_state_and_exposes_what_the_policies_read():
    env = env_for("small-201")
    obs, info = env.reset(seed=0)
    model = DecisionModel.from_env(env)
    minfo = model.info()
    for key in ("frontier_distance_m", "frontier_info", "frontier_size_m", "frontier_xy"):
        np.testing.assert_array_equal(minfo[key], info[key])
    np.testing.assert_array_equal(model.obs()["action_mask"], obs["action_mask"])
    assert minfo["coverage"] == pytest.approx(info["coverage"], abs=1e-12)
    assert model.coverage() == pytest.approx(env.coverage(), abs=1e-12)
    assert (model.steps, model.global_steps, model.max_steps) == (0, 0, env.max_steps)
    assert model.world.pose == env.world.pose
    assert model.world.lidar.spec == env.world.lidar.spec
    assert model.world.lidar.offset == env.world.lidar.offset
    assert not model.done
    # After an env step the model starts from there.
    env.step(int(np.flatnonzero(obs["action_mask"])[0]))
    model = DecisionModel.from_env(env)
    assert model.steps == env.steps > 0 and model.trajectory == env.trajectory


def test_building_and_running_a_model_leaves_the_env_unchanged():
    env = env_for("middle-201")
    obs, info = env.reset(seed=0)
    env.step(GreedyInfoPolicy().select(obs, info))
    before = env_state(env)
    model = DecisionModel.from_env(env)
    branch = model.copy()
    for m in (model, branch):
        o, i = m.obs(), m.info()
        for _ in range(3):
            if m.done:
                break
            o, _, _, _, i = m.step(GreedyInfoPolicy().select(o, i))
    assert model.steps > env.steps
    assert_same_state(before, env_state(env))


def test_copies_are_independent_and_deterministic():
    env = env_for("middle-200")
    env.reset(seed=0)
    model = DecisionModel.from_env(env)
    a, b = model.copy(), model.copy()
    _, ra, ta, _, ia = a.step(0)
    assert model.steps == 0 and b.steps == 0
    _, rb, tb, _, ib = b.step(0)
    assert (ra, ta) == (rb, tb) and a.world.pose == b.world.pose
    np.testing.assert_array_equal(a.grid.log_odds, b.grid.log_odds)
    np.testing.assert_array_equal(ia["local_curve"]["coverage"], ib["local_curve"]["coverage"])
    assert ia["goal_status"] == ib["goal_status"]


def test_model_runs_the_depth_regime_with_its_own_sensor():
    env = env_for("small-201", sensor="depth")
    env.reset(seed=0)
    model = DecisionModel.from_env(env)
    assert model.world.lidar.spec == env.world.lidar.spec
    assert model.world.lidar.spec.fov < np.pi  # the narrow fan, not the lidar
    assert model.world.lidar.offset == env.world.lidar.offset
    step, cov, decisions = model_greedy_episode(model)
    assert decisions >= 1 and step[-1] <= model.max_steps
    assert np.all(np.diff(cov) >= -1e-12) and cov[-1] > cov[0]


def test_kinematic_world_stops_before_a_wall():
    grid = np.zeros((40, 40), np.int8)
    grid[:, 30:] = 1  # a wall from x = 1.5 m on
    plan = FloorPlan(grid, 0.05, start=(0.5, 1.0, 0.0))
    world = KinematicWorld(
        plan, make_config(sensor="lidar").robot, Lidar(YDLIDAR_X2L), 0.25, (1.0, 1.0, 0.0)
    )
    r = world.step(0.0, 1.0)  # a turn in place in the open: the full w_max * dt
    assert r.pose == pytest.approx((1.0, 1.0, 0.25)) and not r.collided and r.distance == 0.0
    world.pose = (1.0, 1.0, 0.0)
    r = world.step(1.0, 0.0)
    assert r.pose[0] == pytest.approx(1.25) and not r.collided and r.distance == pytest.approx(0.25)
    r = world.step(1.0, 0.0)  # the front would reach 1.66 m: stops at the last free substep
    assert r.collided and r.pose[0] < 1.5 - 0.5 * 0.322 + 1e-9 and r.distance < 0.25
    assert not world.hits(np.asarray([r.pose])).any()
    r2 = world.step(1.0, 0.0)
    assert r2.collided and r2.distance == 0.0 and r2.pose == r.pose
    scan = world.scan()
    ahead = np.argmin(np.abs(scan.angles))
    assert scan.hit[ahead] and scan.ranges[ahead] == pytest.approx(1.5 - r.pose[0])


def test_errors_are_clear():
    env = env_for("small-200")
    with pytest.raises(ValueError, match="after reset"):
        DecisionModel.from_env(env)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="refresh_every"):
        DecisionModel.from_env(env, refresh_every=0)
    with pytest.raises(TypeError, match="from_env"):
        DecisionModel()
    model = DecisionModel.from_env(env)
    with pytest.raises(ValueError, match="cannot be reset"):
        model.reset()
    with pytest.raises(TypeError):
        model.step(1.5)
    with pytest.raises(ValueError, match="dt"):
        KinematicWorld(env.plan, env.config.robot, Lidar(YDLIDAR_X2L), 0.0, (1.0, 1.0, 0.0))


@pytest.mark.parametrize("name", ["small-200", "middle-200"])
def test_model_and_env_agree_on_a_greedy_info_episode_in_the_depth_regime(name):
    """The depth regime, the one the learned policy is trained for in the model: seeded
    Greedy-Info steps to 90 % within 5 % (or 2 local steps) of the pymunk env's."""
    env = env_for(name, sensor="depth")
    r = run_episode(env, GreedyInfoPolicy(), seed=0)
    env.reset(seed=0)
    step, cov, _ = model_greedy_episode(DecisionModel.from_env(env))
    ours, theirs = first_step_at(step, cov, 0.90), r.steps_to(0.90)
    assert ours is not None and theirs is not None
    assert abs(ours - theirs) <= max(2, 0.05 * theirs), (ours, theirs)
