"""The privileged oracle: it picks valid frontiers, deterministically, never changes the live
env, and its decision depends on the ground truth, which the baseline policies never read."""

from __future__ import annotations

import numpy as np
import pytest

from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy, policy_names
from cso_tutorial.exploration.oracle import (
    ORACLE_NAME,
    OraclePolicy,
    register_oracle,
    run_privileged_episode,
)
from cso_tutorial.exploration.policies import POLICIES
from cso_tutorial.exploration.scenes import scenes
from cso_tutorial.world import FloorPlan, RayCaster
from cso_tutorial.world.floorplan import OCCUPIED

VAL = {s.name: s for s in scenes("val")}
#: A cheap lookahead for the tests: one rollout per candidate, the 3 nearest, 60 local steps.
FAST = {"samples": 1, "max_candidates": 3, "horizon_steps": 60, "score": "shortfall"}


def reset_env(name: str, seed: int = 0) -> tuple[ExplorationEnv, dict, dict]:
    env = ExplorationEnv(
        plan=VAL[name].floorplan(), config=make_config(sensor="lidar", map_channels=False)
    )
    obs, info = env.reset(seed=seed)
    return env, obs, info


def oracle(env: ExplorationEnv, **kwargs) -> OraclePolicy:
    policy = OraclePolicy(**{**FAST, **kwargs})
    policy.bind(env)
    return policy


def env_state(env: ExplorationEnv) -> dict:
    dec = env.decision
    return {
        "log_odds": env.grid.log_odds.copy(),
        "pose": env.world.pose,
        "lists": (list(env.trajectory), list(env.path_nodes), list(env.blacklist)),
        "counters": (env.steps, env.global_steps, env.path_m, env.last_goal_xy),
        "decision": (dec.distance_m.copy(), dec.info_bits_m2.copy(), dec.valid.copy()),
        "field_cache": dec.distance_field._full is None,
        "local": (env.local.goal_xy, env.local.field),
        "rng": env.np_random.bit_generator.state,
        "world": (env.world.plan, env.world.caster),
    }


def walled_off(env: ExplorationEnv, row: int) -> FloorPlan:
    """The env's plan with every unknown free cell nearer frontier ``row``'s goal than any other
    frontier goal made solid: behind that frontier there is nothing left to explore."""
    plan = env.plan
    goals = env.decision.goal_ij
    ii, jj = np.nonzero(env.grid.unknown & plan.free)
    nearest = np.argmin(
        np.hypot(ii[:, None] - goals[None, :, 0], jj[:, None] - goals[None, :, 1]), 1
    )
    grid = plan.grid.copy()
    grid[ii[nearest == row], jj[nearest == row]] = OCCUPIED
    return FloorPlan(grid, plan.resolution, plan.origin, plan.start, plan.circles, "walled")


def swap_ground_truth(env: ExplorationEnv, plan: FloorPlan) -> None:
    """Replace the ground truth of a reset env (its plan and its world's) by ``plan``."""
    env.plan = plan
    env.world.plan = plan
    env.world.caster = RayCaster(plan.boxes, plan.circles)


@pytest.mark.parametrize(("name", "seed"), [("small-201", 0), ("middle-200", 3)])
def test_oracle_picks_a_valid_frontier_deterministically(name, seed):
    env, obs, info = reset_env(name, seed)
    a = oracle(env).select(obs, info)
    assert obs["action_mask"][a] == 1
    again = oracle(env)
    assert again.select(obs, info) == a
    assert again.last_scores == oracle_scores(env, obs, info)
    assert set(again.last_scores) <= set(np.flatnonzero(obs["action_mask"]).tolist())


def oracle_scores(env, obs, info) -> dict:
    policy = oracle(env)
    policy.select(obs, info)
    return policy.last_scores


def test_oracle_works_with_the_depth_camera():
    env = ExplorationEnv(
        plan=VAL["middle-201"].floorplan(), config=make_config(map_channels=False, sensor="depth")
    )
    obs, info = env.reset(seed=0)
    assert env.world.lidar.spec.fov < 2.0  # the 67.9-degree fan
    before = env.grid.log_odds.copy()
    a = oracle(env).select(obs, info)
    assert obs["action_mask"][a] == 1
    np.testing.assert_array_equal(before, env.grid.log_odds)


def test_lookahead_never_changes_the_live_env():
    env, obs, info = reset_env("middle-200")
    obs, _, _, _, info = env.step(int(np.flatnonzero(obs["action_mask"])[0]))
    before = env_state(env)
    policy = oracle(env, samples=2, max_candidates=None)
    a = policy.select(obs, info)
    assert sum(policy.lookahead_decisions) > 1
    after = env_state(env)
    np.testing.assert_array_equal(before.pop("log_odds"), after.pop("log_odds"))
    for x, y in zip(before.pop("decision"), after.pop("decision"), strict=True):
        np.testing.assert_array_equal(x, y)
    assert before.pop("local")[1] is after.pop("local")[1]
    assert before == after
    # The env then steps exactly as it would have without the lookahead.
    twin, tobs, tinfo = reset_env("middle-200")
    twin.step(int(np.flatnonzero(tobs["action_mask"])[0]))
    _, r1, *_ = env.step(a)
    _, r2, *_ = twin.step(a)
    assert r1 == r2 and env.world.pose == twin.world.pose


@pytest.mark.parametrize("name", ["greedy-dist", "greedy-info", "random"])
def test_baselines_never_read_the_ground_truth(name):
    """A baseline reads obs and info only: with the env's floor plan swapped for another after
    reset, it makes the same decision from the same obs/info. (A privileged policy would be
    bound to the env; the baselines are not privileged.)"""
    env, obs, info = reset_env("small-200")
    policy = make_policy(name, seed=7)
    assert not getattr(policy, "privileged", False)
    policy.reset()
    a = policy.select(obs, info)
    swap_ground_truth(env, walled_off(env, a))
    policy.reset()
    assert policy.select(obs, info) == a


def test_the_oracle_decision_depends_on_the_ground_truth():
    env, obs, info = reset_env("small-200")
    first = oracle(env)
    a = first.select(obs, info)
    swap_ground_truth(env, walled_off(env, a))
    second = oracle(env)
    b = second.select(obs, info)
    assert b != a and obs["action_mask"][b] == 1
    assert second.last_scores != first.last_scores


def test_registry_and_privileged_marking(monkeypatch):
    assert OraclePolicy.privileged is True and "privileged" in OraclePolicy.label.lower()
    # The registry holds the oracle already (a lazy path); registering replaces it with the
    # factory. monkeypatch puts the built-in entry back afterwards, for the tests that follow.
    monkeypatch.setitem(POLICIES, ORACLE_NAME, POLICIES[ORACLE_NAME])
    register_oracle()
    assert ORACLE_NAME in policy_names()
    policy = make_policy(ORACLE_NAME, seed=1, samples=1)
    assert isinstance(policy, OraclePolicy) and policy.name == "oracle"


def test_privileged_episode_binds_and_finishes():
    env = ExplorationEnv(
        plan=VAL["small-202"].floorplan(), config=make_config(sensor="lidar", map_channels=False)
    )
    policy = OraclePolicy(**FAST)
    r = run_privileged_episode(env, policy, seed=0)
    assert policy.env is env and r.final_coverage >= 0.9 and len(policy.planning_ms) >= 1


def test_errors_are_clear():
    env, obs, info = reset_env("small-200")
    with pytest.raises(ValueError, match="bind"):
        OraclePolicy().select(obs, info)
    with pytest.raises(ValueError, match="ExplorationEnv"):
        OraclePolicy().bind("env")
    other, oobs, _ = reset_env("small-201")
    with pytest.raises(ValueError, match="mask"):
        oracle(other).select(obs, info)
    with pytest.raises(ValueError, match="no valid frontier"):
        oracle(env).select({"action_mask": np.zeros_like(obs["action_mask"])}, info)
    for kwargs, field in (
        ({"target": 1.5}, "target"),
        ({"target": True}, "target"),
        ({"horizon_steps": 0}, "horizon_steps"),
        ({"max_candidates": 2.5}, "max_candidates"),
        ({"samples": 0}, "samples"),
        ({"score": "fast"}, "score"),
        ({"margin": 1.0}, "margin"),
        ({"jitter_rad": float("nan")}, "jitter_rad"),
    ):
        with pytest.raises(ValueError, match=field):
            OraclePolicy(**kwargs)


def test_a_limited_candidate_set_keeps_greedy_infos_choice():
    # Five valid frontiers; the most informative one (Greedy-Info's choice) is the farthest.
    d = np.array([1.0, 1.5, 2.0, 2.5, 3.0, np.inf])
    i = np.array([5.0, 1.0, 4.0, 2.0, 9.0, 0.0])
    mask = np.array([1, 1, 1, 1, 1, 0], bool)
    info = {"frontier_distance_m": d, "frontier_info": i}
    rows = OraclePolicy(max_candidates=3)._candidates(mask, info)
    assert rows.tolist() == [4, 0, 1]  # Greedy-Info's choice first, then the 2 nearest others
    everything = OraclePolicy(max_candidates=None)._candidates(mask, info)
    assert everything.tolist() == [4, 0, 2, 3, 1]  # Greedy-Info's order: entropy, then distance
