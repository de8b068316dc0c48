"""The exploration env, the baseline global policies and the episode metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cso_tutorial.exploration as ex
from cso_tutorial.exploration import (
    F_MAX,
    N_MAX,
    P_MAX,
    ExplorationEnv,
    GreedyDistPolicy,
    GreedyInfoPolicy,
    NearestFrontierCostPolicy,
    RandomPolicy,
    make_config,
    make_policy,
    run_episode,
)
from cso_tutorial.exploration.env import GoalStatus
from cso_tutorial.exploration.metrics import Termination
from cso_tutorial.exploration.observation import UNREACHABLE_M, valid_distance_mask
from cso_tutorial.exploration.policies import (
    POLICIES,
    check_policy_name,
    register_policy,
)
from cso_tutorial.world import generate_floorplan


class _NoTiming(gym.Wrapper):
    """Drops the wall-time info keys (``*_ms``), the only non-reproducible part of an episode,
    so that gymnasium's determinism checks can compare infos."""

    @staticmethod
    def _strip(info: dict) -> dict:
        return {k: v for k, v in info.items() if not k.endswith("_ms")}

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._strip(info)

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return obs, r, term, trunc, self._strip(info)


@pytest.fixture(scope="module")
def small_plan():
    return generate_floorplan("small", 1)


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped")
def test_registered_and_passes_check_env():
    env = gym.make(ex.ENV_ID, category="small", map_seed=2)
    assert isinstance(env.unwrapped, ExplorationEnv)
    check_env(_NoTiming(ExplorationEnv(category="small", map_seed=2)), skip_render_check=True)


def test_observation_layout(small_plan):
    env = ExplorationEnv(plan=small_plan, config=make_config(sensor="lidar", map_channels=True))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["map"].shape == (6, 120, 120) and obs["nodes"].shape == (N_MAX, 5)
    assert obs["edges"].shape == (N_MAX, N_MAX) and obs["action_mask"].shape == (F_MAX,)
    n = info["n_frontiers"]
    d = info["frontier_distance_m"][:n]
    assert n > 0 and np.all(np.diff(d) >= 0)  # frontier rows sorted by distance
    np.testing.assert_array_equal(obs["node_mask"][:n], 1)
    np.testing.assert_array_equal(obs["node_mask"][n:F_MAX], 0)
    np.testing.assert_array_equal(obs["nodes"][:n, 2], 1.0)  # semantic: frontier
    # One path node after reset: the robot itself, at (0, 0), history label 1.
    np.testing.assert_array_equal(obs["node_mask"][F_MAX:], [1] + [0] * (P_MAX - 1))
    np.testing.assert_array_equal(obs["nodes"][F_MAX], [0, 0, 0, 1, 0])
    # Frontier (x, y) relative to the robot in units of 10 m.
    x, y, _ = env.world.pose
    np.testing.assert_allclose(
        obs["nodes"][:n, :2] * 10.0, info["frontier_xy"][:n] - (x, y), atol=1e-5
    )
    # Edges: geodesic robot <-> frontier, Euclidean frontier <-> frontier, padding 1000.
    np.testing.assert_allclose(obs["edges"][F_MAX, :n], d, rtol=1e-6)
    np.testing.assert_allclose(obs["edges"][:n, F_MAX], d, rtol=1e-6)
    fxy = info["frontier_xy"][:n]
    np.testing.assert_allclose(obs["edges"][0, 1], np.linalg.norm(fxy[0] - fxy[1]), rtol=1e-6)
    assert (obs["edges"][n:F_MAX] == UNREACHABLE_M).all()
    assert (obs["edges"][F_MAX + 1 :] == UNREACHABLE_M).all()
    # The mask is the shared valid-distance range (written out, not the env's own function).
    assert obs["action_mask"].tolist() == brute_force_mask(
        info["frontier_distance_m"], env.config.delta_m
    )
    np.testing.assert_array_equal(obs["action_mask"], info["action_mask"])
    np.testing.assert_array_equal(obs["action_mask"].astype(bool), env.action_masks())
    assert obs["map"].max() == 1.0 and obs["map"].min() == 0.0


def brute_force_mask(distances_m, delta_m: float) -> list[int]:
    """The valid-distance range by its definition, one frontier at a time: frontier f is valid
    when it is reachable (a finite distance below UNREACHABLE_M) and D_f <= D_min + delta, D_min
    being the smallest distance of a reachable frontier."""
    reachable = [
        k for k, d in enumerate(distances_m) if d != np.inf and d == d and d < UNREACHABLE_M
    ]
    if not reachable:
        return [0] * len(distances_m)
    d_min = min(float(distances_m[k]) for k in reachable)
    return [int(k in reachable and distances_m[k] <= d_min + delta_m) for k in range(F_MAX)]


@pytest.mark.parametrize("delta_m", [0.5, 1.0, 4.0])
def test_action_mask_is_the_valid_distance_range_at_every_decision(small_plan, delta_m):
    env = ExplorationEnv(
        plan=small_plan, config=make_config(sensor="lidar", map_channels=False, delta_m=delta_m)
    )
    obs, info = env.reset(seed=0)
    policy = make_policy("greedy-info")
    masked_reachable = 0
    done = False
    while not done:
        expected = brute_force_mask(info["frontier_distance_m"], delta_m)
        assert obs["action_mask"].tolist() == expected
        assert info["action_mask"].tolist() == expected
        assert env.action_masks().astype(int).tolist() == expected
        assert sum(expected) >= 1  # the nearest reachable frontier always passes
        d = info["frontier_distance_m"]
        masked_reachable += sum(np.isfinite(d[k]) and not expected[k] for k in range(F_MAX))
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info)[0])
        done = terminated or truncated
    if delta_m < 4.0:  # a narrow range must have left reachable frontiers out
        assert masked_reachable > 0


def test_statuses_are_str_enums(small_plan):
    env = ExplorationEnv(plan=small_plan, config=make_config(sensor="lidar", map_channels=False))
    obs, info = env.reset(seed=0)
    obs, *_, info = env.step(0)
    assert isinstance(info["goal_status"], GoalStatus)
    assert info["goal_status"] in {s.value for s in GoalStatus}
    assert f"{GoalStatus.OUT_OF_STEPS}" == str(GoalStatus.OUT_OF_STEPS) == "out of steps"
    r = run_episode(env, make_policy("greedy-dist"), seed=0)
    assert isinstance(r.termination, Termination) and r.summary()["termination"] == r.termination
    assert f"{Termination.STEP_BUDGET}" == "step budget"


def test_same_seed_same_episode():
    env = ExplorationEnv(category="small", config=make_config(sensor="lidar", map_channels=False))
    a = run_episode(env, make_policy("random", seed=3), seed=11)
    traj_a = np.asarray(env.trajectory)
    b = run_episode(env, make_policy("random", seed=3), seed=11)
    np.testing.assert_array_equal(traj_a, np.asarray(env.trajectory))
    np.testing.assert_array_equal(a.coverage, b.coverage)
    assert a.map_name == b.map_name and a.reward == b.reward
    c = run_episode(env, make_policy("random", seed=3), seed=12)
    assert c.map_name != a.map_name  # the map seed is drawn from the env's generator


def test_greedy_dist_covers_a_small_map(small_plan):
    env = ExplorationEnv(plan=small_plan, config=make_config(sensor="lidar", map_channels=False))
    r = run_episode(env, make_policy("greedy-dist"), seed=0)
    assert r.final_coverage >= 0.95
    assert r.steps <= ex.STEP_BUDGET["small"]
    assert r.termination in ("coverage", "no frontier")
    # The curve is per local step and monotone; path and steps to 90 % are consistent.
    np.testing.assert_array_equal(r.step, np.arange(len(r.step)))
    assert np.all(np.diff(r.coverage) >= -1e-12) and np.all(np.diff(r.path_m) >= 0)
    assert r.steps_to(0.9) <= r.steps_to(0.95) <= r.steps
    assert r.path_to(0.9) == r.path_m[r.steps_to(0.9)]
    s = r.summary()
    assert set(s) >= {
        "policy",
        "map",
        "steps",
        "final_coverage",
        "steps_to_90",
        "path_to_90_m",
        "mean_planning_ms",
        "p95_planning_ms",
    }
    assert s["decisions"] == len(r.decision_ms) > 0


def test_reward_is_area_minus_path(small_plan):
    cfg = make_config(
        sensor="lidar", map_channels=False, area_reward_per_m2=0.5, path_cost_per_m=0.25
    )
    env = ExplorationEnv(plan=small_plan, config=cfg)
    obs, info = env.reset(seed=0)
    a0, p0 = info["explored_m2"], info["path_m"]
    obs, r, term, trunc, info = env.step(int(np.flatnonzero(obs["action_mask"])[0]))
    assert r == pytest.approx(0.5 * (info["explored_m2"] - a0) - 0.25 * (info["path_m"] - p0))
    assert len(info["local_curve"]["step"]) <= cfg.local_steps


def test_local_steps_are_bounded(small_plan):
    env = ExplorationEnv(
        plan=small_plan, config=make_config(sensor="lidar", map_channels=False, local_steps=3)
    )
    obs, info = env.reset(seed=0)
    obs, r, term, trunc, info = env.step(0)
    c = info["local_curve"]
    assert 1 <= len(c["step"]) <= 3
    steps = np.diff(
        np.concatenate([[info["path_m"] - c["path_m"][-1] + c["path_m"][0]], c["path_m"]])
    )
    assert steps.max() <= 0.25 + 1e-9  # at most 0.25 m per local step


def test_invalid_action_falls_back_to_nearest(small_plan):
    env = ExplorationEnv(plan=small_plan, config=make_config(sensor="lidar", map_channels=False))
    obs, info = env.reset(seed=0)
    goal0 = tuple(info["frontier_xy"][0])
    obs, r, term, trunc, info = env.step(F_MAX - 1)
    assert info["invalid_action"] and info["goal_xy"] == goal0


def test_step_budget_truncates(small_plan):
    env = ExplorationEnv(
        plan=small_plan, config=make_config(sensor="lidar", map_channels=False, max_steps=10)
    )
    r = run_episode(env, make_policy("greedy-dist"), seed=0)
    assert r.steps == 10 and r.termination == "step budget"


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="dt"):
        make_config(sensor="lidar", dt=0.5)  # 0.5 m per local step
    with pytest.raises(ValueError, match="coverage_goal"):
        make_config(sensor="lidar", coverage_goal=1.5)
    with pytest.raises(ValueError, match="unknown ExplorationConfig fields"):
        make_config(sensor="lidar", speed=3)
    with pytest.raises(ValueError, match="category"):
        ExplorationEnv(category="huge")


# ------------------------------------------------------------------------------ policies
def _case(d, info, mask=None, size=None):
    """Hand-made (obs, info) with frontier distances, entropies and a mask."""
    n = len(d)
    dist = np.full(F_MAX, np.inf)
    dist[:n] = d
    ent = np.zeros(F_MAX)
    ent[:n] = info
    sz = np.zeros(F_MAX)
    sz[:n] = size if size is not None else 1.0
    m = np.zeros(F_MAX, np.int8)
    m[:n] = valid_distance_mask(np.asarray(d, float), 4.0) if mask is None else mask
    return {"action_mask": m}, {
        "frontier_distance_m": dist,
        "frontier_info": ent,
        "frontier_size_m": sz,
    }


def test_greedy_dist_takes_nearest_ties_to_most_information():
    obs, info = _case([3.0, 2.0, 2.0, 2.5], [9.0, 1.0, 4.0, 8.0])
    assert GreedyDistPolicy().act(obs, info)[0] == 2  # 2.0 m twice: more information wins
    obs, info = _case([3.0, 2.0, 2.03, 2.5], [9.0, 1.0, 4.0, 8.0])
    assert GreedyDistPolicy().act(obs, info)[0] == 2  # within one cell (5 cm): a tie
    assert GreedyDistPolicy(dist_tol_m=0.0).act(obs, info)[0] == 1
    obs, info = _case([1.0, 1.0], [5.0, 5.0])
    assert GreedyDistPolicy().act(obs, info)[0] == 0  # exact tie on both: lowest row


def test_greedy_info_takes_most_information_ties_to_nearest():
    obs, info = _case([3.0, 2.0, 1.5, 2.5], [9.0, 4.0, 9.0, 8.0])
    assert GreedyInfoPolicy().act(obs, info)[0] == 2  # I = 9 twice: the nearer wins
    # Outside the valid range (D > D_min + delta) even the most informative is not taken.
    obs, info = _case([1.0, 10.0, 2.0], [1.0, 50.0, 3.0])
    assert obs["action_mask"].tolist()[:3] == [1, 0, 1]
    assert GreedyInfoPolicy().act(obs, info)[0] == 2
    assert GreedyDistPolicy().act(obs, info)[0] == 0


def test_random_and_frontier_cost_policies():
    obs, info = _case([1.0, 10.0, 2.0, np.inf], [1.0, 50.0, 3.0, 0.0])
    picks = {RandomPolicy(seed=s).act(obs, info)[0] for s in range(40)}
    assert picks == {0, 2}
    p = RandomPolicy(seed=5)
    first = [p.act(obs, info)[0] for _ in range(10)]
    p.reset()
    assert [p.act(obs, info)[0] for _ in range(10)] == first
    # explore_lite cost 3 D - size over every reachable frontier, mask or not.
    obs, info = _case([1.0, 10.0, 2.0, np.inf], [0, 0, 0, 0], size=[0.5, 40.0, 4.0, 99.0])
    assert NearestFrontierCostPolicy().act(obs, info)[0] == 1  # 30 - 40 = -10 is the lowest
    assert NearestFrontierCostPolicy(gain_scale=0.0).act(obs, info)[0] == 0
    with pytest.raises(ValueError, match="no valid frontier"):
        GreedyDistPolicy().act({"action_mask": np.zeros(F_MAX, np.int8)}, info)


def test_registry_is_extensible():
    assert {"greedy-dist", "greedy-info", "random", "frontier-cost"} <= set(POLICIES)
    with pytest.raises(ValueError, match="unknown policy 'nope'; allowed: .*greedy-dist"):
        check_policy_name("nope")
    try:
        register_policy("test-lazy", "cso_tutorial.exploration.policies:GreedyInfoPolicy")
        assert isinstance(make_policy("test-lazy"), GreedyInfoPolicy)
    finally:
        POLICIES.pop("test-lazy", None)
    with pytest.raises(ValueError, match="factory"):
        register_policy("bad", 3)


def test_installed_plugin_policies_are_found_without_importing_their_package():
    """The learned policy comes from the ``cso_tutorial.policies`` entry point, as a lazy path:
    exploration never imports (or names) the cso package above it."""
    from cso_tutorial.exploration.policies import policy_names

    assert "cso" in policy_names()
    assert POLICIES["cso"] == "cso_tutorial.cso.policy:make_cso_policy"


def test_exercise_checkers_accept_the_reference_and_reject_a_wrong_answer():
    from cso_tutorial.exploration import exercises as exr

    def greedy_dist(d, i, m, tol=0.05):
        rows = np.flatnonzero(m)
        near = rows[d[rows] <= d[rows].min() + tol]
        return int(near[np.argmax(i[near])])

    def greedy_info(d, i, m):
        rows = np.flatnonzero(m)
        best = rows[i[rows] == i[rows].max()]
        return int(best[np.argmin(d[best])])

    def steps_to(step, cov, thr):
        hit = np.flatnonzero(cov >= thr)
        return int(step[hit[0]]) if hit.size else None

    assert "correct on all" in exr.check_greedy_dist(greedy_dist)
    assert "correct on all" in exr.check_greedy_info(greedy_info)
    assert "correct on all" in exr.check_steps_to(steps_to)
    assert "correct on all" in exr.check_reward(lambda a, m: 0.02 * a - 0.01 * m)
    with pytest.raises(AssertionError):
        exr.check_greedy_dist(lambda d, i, m: int(np.argmin(np.where(m, d, np.inf))))
    with pytest.raises(AssertionError):
        exr.check_greedy_info(lambda d, i, m: int(np.argmax(i)))
    with pytest.raises(AssertionError):
        exr.check_reward(lambda a, m: 0.02 * a)
