"""The short-range navigation envs: checkers, determinism, episode ends, bounds, walls."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import cso_tutorial.navigation as nav
from cso_tutorial.navigation.envs import PROGRESS_WEIGHT, hospital_layout
from cso_tutorial.navigation.hospital import (
    GOAL_CLEARANCE,
    PASS_CLEARANCE,
    START_CLEARANCE,
    geodesic_from,
    solid_with_circles,
)

IDS = list(nav.ENV_IDS.values())
STOP = np.array([-1.0, 0.0], dtype=np.float32)  # v = 0, w = 0
FULL_AHEAD = np.array([1.0, 0.0], dtype=np.float32)  # v = 1 m/s, w = 0


def rollout(env: gym.Env, seed: int, steps: int, action_seed: int = 0):
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append(np.concatenate([obs, [r, term, trunc]]))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_checkers_pass_without_warnings(env_id):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(gym.make(env_id).unwrapped)
        sb3_check_env(gym.make(env_id).unwrapped)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout_bit_for_bit(env_id):
    a = rollout(gym.make(env_id), seed=3, steps=400)
    env = gym.make(env_id)
    rollout(env, seed=11, steps=150)  # history must not matter for a seeded reset
    b = rollout(env, seed=3, steps=400)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = rollout(gym.make(env_id), seed=4, steps=10)
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("env_id", IDS)
def test_observations_inside_space_over_10k_random_steps(env_id):
    env = gym.make(env_id)
    space = env.observation_space
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    for _ in range(10_000):
        assert obs.dtype == np.float32 and space.contains(obs)
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        assert r in (-1.0, 0.0, 1.0)  # sparse reward by default
        if term or trunc:
            obs, _ = env.reset()


def test_observation_layout_matches_the_geometry():
    env = nav.ShortRangeNavEnv()
    obs, info = env.reset(seed=5)
    x, y, th = env.world.pose
    r = math.hypot(env.goal[0] - x, env.goal[1] - y)
    bearing = math.atan2(env.goal[1] - y, env.goal[0] - x) - th
    bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
    assert obs.shape == (63,)
    assert obs[0] == pytest.approx(r / 10, abs=1e-6)
    assert obs[1] == pytest.approx(bearing / math.pi, abs=1e-6)
    np.testing.assert_allclose(obs[2:], env.world.scan().ranges / 10, atol=1e-6)
    assert info["distance_to_goal"] == pytest.approx(r)


def test_denormalise_action_and_inverse():
    assert nav.denormalise_action(np.array([-1.0, -1.0])) == (0.0, -1.0)
    assert nav.denormalise_action(np.array([1.0, 1.0])) == (1.0, 1.0)
    assert nav.denormalise_action(np.array([0.0, 0.5])) == (0.5, 0.5)
    assert nav.denormalise_action(np.array([3.0, -7.0])) == (1.0, -1.0)  # clipped
    np.testing.assert_allclose(nav.normalise_command(0.25, -0.5), [-0.5, -0.5])


def test_start_and_goal_satisfy_the_sampling_rules():
    env = nav.ShortRangeNavEnv()
    for seed in range(40):
        _, info = env.reset(seed=seed)
        plan, masks = hospital_layout(env.layout_seed + env.layout_index)
        x, y, _ = env.world.pose
        i, j = plan.world_to_cell(x, y)
        gi, gj = plan.world_to_cell(*env.goal)
        assert masks.clearance[i, j] >= START_CLEARANCE
        assert masks.clearance[gi, gj] >= GOAL_CLEARANCE
        assert masks.component[i, j] == masks.component[gi, gj] > 0
        assert 1.0 <= info["start_distance"] <= 10.0
        assert info["start_distance"] <= info["geodesic_distance"] + 0.3
        assert info["geodesic_distance"] <= 1.5 * info["start_distance"] + 1e-9
        assert info["min_range"] >= 0.30


def test_terminates_on_scripted_collision():
    env = nav.ShortRangeNavEnv()
    hits = 0
    for seed in range(20):
        env.reset(seed=seed)
        for _ in range(300):
            _, r, term, trunc, info = env.step(FULL_AHEAD)
            if term or trunc:
                break
        if info["collision"]:
            hits += 1
            assert term and not trunc and r == -1.0 and not info["success"]
            assert info["min_range"] < nav.COLLISION_RANGE or info["contact"]
            assert info["beam_collision"] == (info["min_range"] < nav.COLLISION_RANGE)
    assert hits >= 10  # driving straight at full speed hits something in most episodes


@pytest.mark.parametrize("env_id", IDS)
def test_terminates_on_scripted_arrival(env_id):
    env = gym.make(env_id)
    policy = nav.GapFollower()
    for seed in range(10):
        result = nav.run_episode(env, policy, seed)
        if result.success:
            break
    assert result.success and not result.timeout and result.ret == 1.0
    # the episode ended at the goal radius
    assert env.unwrapped._dist < nav.GOAL_RADIUS


def test_truncates_at_the_step_limit():
    env = nav.ShortRangeNavEnv(max_episode_steps=25)
    env.reset(seed=0)
    for k in range(1, 26):
        _, r, term, trunc, _ = env.step(STOP)  # standing still: never a goal (d >= 1 m)
        assert not term and r == 0.0
        assert trunc == (k == 25)
    simple = nav.ShortRangeNavSimpleEnv()
    simple.reset(seed=0)
    spin = np.array([-1.0, 1.0], dtype=np.float32)  # turn in place forever
    for k in range(1, 1001):
        _, _, term, trunc, _ = simple.step(spin)
        assert not term and trunc == (k == 1000)


def test_simple_env_ends_out_of_range():
    env = nav.ShortRangeNavSimpleEnv()
    obs, info = env.reset(seed=1)
    while abs(obs[1]) < 0.95:  # turn away from the goal, then drive
        obs, *_ = env.step(np.array([-1.0, 1.0], dtype=np.float32))
    for _ in range(200):
        obs, r, term, trunc, info = env.step(FULL_AHEAD)
        if term:
            break
    assert term and info["out_of_range"] and r == 0.0 and not info["success"]
    assert info["distance_to_goal"] > info["start_distance"] + 3.5


def test_no_passing_through_walls_at_top_speed():
    env = nav.ShortRangeNavEnv()
    for seed in range(12):
        env.reset(seed=seed)
        plan, masks = hospital_layout(env.layout_seed + env.layout_index)
        solid = solid_with_circles(plan)
        world = env.world
        w = 0.3 if seed % 2 else -0.3
        for _ in range(150):  # keep pushing after contact, past the env's termination
            world.step(1.0, w)
            x, y, _ = world.pose
            i, j = plan.world_to_cell(x, y)
            assert not solid[i, j]
            # the centre never gets closer to an obstacle than the half width minus 5 cm
            assert masks.clearance[i, j] >= 0.2
            assert world.penetration() <= 0.0051


def test_shaped_reward_is_progress_plus_terminal():
    env = nav.ShortRangeNavEnv(reward_mode="shaped")
    result = nav.run_episode(env, nav.GapFollower(), seed=0)
    d0 = env._start_dist
    terminal = 1.0 if result.success else (-1.0 if result.collision else 0.0)
    assert result.ret == pytest.approx(PROGRESS_WEIGHT * (d0 - env._dist) + terminal, abs=1e-9)


def test_gap_follower_success_rate_on_fixed_seeds():
    summary = nav.summarise(nav.evaluate(nav.ShortRangeNavEnv(), nav.GapFollower(), range(30)))
    assert summary["success_rate"] >= 0.6
    assert summary["collision_rate"] <= 0.1
    simple = nav.summarise(nav.evaluate(nav.ShortRangeNavSimpleEnv(), nav.GapFollower(), range(20)))
    assert simple["success_rate"] == 1.0


def test_hospital_layouts_are_deterministic_and_hospital_like():
    a, b = nav.generate_hospital(7), nav.generate_hospital(7)
    np.testing.assert_array_equal(a.grid, b.grid)
    np.testing.assert_array_equal(a.circles, b.circles)
    for seed in range(6):
        plan = nav.generate_hospital(seed)
        assert len(plan.circles) >= 1  # standing people
        assert 14.0 * 10.0 <= plan.width_m * plan.height_m <= 22.0 * 14.0 + 1.0
        masks = nav.nav_masks(plan)
        big = np.bincount(masks.component.ravel())[1:].max() * plan.cell_area_m2
        assert big >= 40.0  # wards and corridor joined through doors
    with pytest.raises(ValueError, match="seed"):
        nav.generate_hospital(-1)


def test_geodesic_is_at_least_straight_distance():
    plan, masks = hospital_layout(0)
    i, j = masks.start_cells[len(masks.start_cells) // 2]
    x, y = plan.cell_to_world(i, j)
    geo = geodesic_from(plan, masks, float(x), float(y))
    h, w = geo.shape
    size = plan.resolution * masks.coarse
    cx = (np.arange(w) + 0.5) * size
    cy = (np.arange(h) + 0.5) * size
    euc = np.hypot(cx[None, :] - x, cy[:, None] - y)
    finite = np.isfinite(geo)
    assert finite.sum() > 100
    assert (geo[finite] >= euc[finite] - 0.25).all()
    assert PASS_CLEARANCE < GOAL_CLEARANCE < START_CLEARANCE


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"reward_mode": "dense"}, "reward_mode"),
        ({"render_mode": "video"}, "render_mode"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"n_layouts": 0}, "n_layouts"),
        ({"goal_distance": (5.0, 1.0)}, "goal_distance"),
        ({"goal_distance": (1.0, math.inf)}, r"goal_distance must be .*<= 26\.08 metres"),
        ({"goal_distance": (math.nan, 3.0)}, r"goal_distance must be .*0 < min <= max"),
        ({"goal_distance": (0.0, 3.0)}, r"goal_distance must be .*0 < min <= max"),
        ({"goal_distance": (1.0, 30.0)}, r"<= 26\.08 metres \(the diagonal of the largest"),
        ({"goal_distance": ("1", 3.0)}, r"goal_distance must be two numbers"),
        ({"goal_distance": (True, 3.0)}, r"goal_distance must be two numbers"),
        ({"goal_distance": (1.0, 2.0, 3.0)}, r"goal_distance must be a pair \(min, max\)"),
        ({"max_detour": 0.5}, "max_detour"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        nav.ShortRangeNavEnv(**kwargs)


def test_render_rgb_array():
    env = gym.make(IDS[0], render_mode="rgb_array")
    env.reset(seed=0)
    env.step(FULL_AHEAD)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 10  # not a blank canvas
    env.close()
