"""Bad input to the exploration env and its policies fails clearly, before anything changes.

``ExplorationEnv.step`` takes an integer frontier row of ``Discrete(F_MAX)``: a Python int, a numpy
integer scalar or a 0-d integer array. Everything else (bool, str, any float, nan, inf, an array
with elements) is a TypeError, an integer out of range a ValueError, and neither touches the
env's state. A reachable row outside the valid-distance mask is accepted (the explore_lite
baseline ignores the mask); a padded row falls back to row 0. ``reset(options={"start": ...})``
refuses a pose off the plan's explorable free space (inside a thick wall, in a pocket cut off from
the plan's start, outside the map) and still takes every plan start and seeded random start.
"""

from __future__ import annotations

import enum
import re

import numpy as np
import pytest

from cso_tutorial.exploration import (
    F_MAX,
    ExplorationEnv,
    GreedyDistPolicy,
    GreedyInfoPolicy,
    NearestFrontierCostPolicy,
    make_config,
    start_pose,
)
from cso_tutorial.settings import data_dir
from cso_tutorial.world import generate_floorplan
from cso_tutorial.world.floorplan import FREE, OCCUPIED, FloorPlan
from cso_tutorial.world.mapio import load_map


@pytest.fixture(scope="module")
def small_plan():
    return generate_floorplan("small", 1)


def _env(plan, **overrides) -> tuple[ExplorationEnv, dict, dict]:
    env = ExplorationEnv(plan=plan, config=make_config(map_channels=False, **overrides))
    obs, info = env.reset(seed=0)
    return env, obs, info


def _state(env: ExplorationEnv) -> tuple:
    """Everything a step changes."""
    return (
        env.steps,
        env.path_m,
        env.global_steps,
        env.world.pose,
        env.grid.log_odds.tobytes(),
        list(env.trajectory),
        list(env.path_nodes),
        list(env.blacklist),
        env.last_goal_xy,
        id(env.decision),
    )


class _Row(enum.IntEnum):
    FIRST = 1


ACCEPTED = [
    pytest.param(1, id="int"),
    pytest.param(np.int64(1), id="np.int64"),
    pytest.param(np.uint8(1), id="np.uint8"),
    pytest.param(np.int32(1), id="np.int32"),
    pytest.param(np.array(1), id="0-d int array"),
    pytest.param(_Row.FIRST, id="IntEnum"),
]


@pytest.mark.parametrize("action", ACCEPTED)
def test_integer_actions_are_accepted_and_equal_the_int(small_plan, action):
    ref, _, _ = _env(small_plan)
    obs_ref, r_ref, *_, info_ref = ref.step(1)
    env, _, _ = _env(small_plan)
    obs, r, *_, info = env.step(action)
    assert r == r_ref and info["goal_xy"] == info_ref["goal_xy"]
    assert not info["invalid_action"]
    np.testing.assert_array_equal(obs["nodes"], obs_ref["nodes"])
    assert env.trajectory == ref.trajectory


NOT_INTEGERS = [
    pytest.param(np.nan, id="nan"),
    pytest.param(np.inf, id="inf"),
    pytest.param(-np.inf, id="-inf"),
    pytest.param("3", id="str"),
    pytest.param(True, id="True"),
    pytest.param(False, id="False"),
    pytest.param(np.True_, id="np.True_"),
    pytest.param(np.array(True), id="0-d bool array"),
    pytest.param(2.5, id="2.5"),
    pytest.param(2.0, id="integral float 2.0"),
    pytest.param(np.float64(1.0), id="np.float64"),
    pytest.param(np.array(1.0), id="0-d float array"),
    pytest.param(np.array([1, 2]), id="array (2,)"),
    pytest.param(np.array([1]), id="array (1,)"),
    pytest.param([1], id="list"),
    pytest.param(None, id="None"),
]


@pytest.mark.parametrize("action", NOT_INTEGERS)
def test_non_integer_actions_raise_type_error_before_any_change(small_plan, action):
    env, _, _ = _env(small_plan)
    before = _state(env)
    with pytest.raises(TypeError, match=r"action must be an integer frontier row 0 \.\. 63"):
        env.step(action)
    assert _state(env) == before


@pytest.mark.parametrize("action", [-1, F_MAX, F_MAX + 7, 10**12, np.int64(-3), np.array(F_MAX)])
def test_out_of_range_actions_raise_value_error_before_any_change(small_plan, action):
    env, _, _ = _env(small_plan)
    before = _state(env)
    with pytest.raises(ValueError, match=rf"action {int(action)} is out of range.*0 \.\. 63"):
        env.step(action)
    assert _state(env) == before


def test_a_rejected_action_leaves_the_episode_as_if_it_never_came(small_plan):
    ref, _, _ = _env(small_plan)
    env, _, _ = _env(small_plan)
    for bad in ("0", 0.0, -1, np.array([0, 1])):
        with pytest.raises((TypeError, ValueError)):
            env.step(bad)
    for action in (0, 1, 0):
        obs_ref, r_ref, *_, info_ref = ref.step(action)
        obs, r, *_, info = env.step(action)
        assert r == r_ref and info["goal_status"] == info_ref["goal_status"]
        np.testing.assert_array_equal(obs["edges"], obs_ref["edges"])
    assert env.trajectory == ref.trajectory


def test_rejected_even_after_the_episode_ended(small_plan):
    env, obs, info = _env(small_plan)
    env.decision.distance_m[:] = np.inf  # no reachable frontier left
    with pytest.raises(TypeError, match="action"):
        env.step("0")
    *_, terminated, truncated, info = env.step(0)
    assert terminated and not truncated and info["goal_status"] == "no frontier"


def test_a_reachable_row_outside_the_mask_is_driven_to(small_plan):
    # delta 0.5 m: at reset row 2 (2.6 m, the nearest being 1.8 m) is reachable but masked.
    env, obs, info = _env(small_plan, delta_m=0.5)
    d = info["frontier_distance_m"]
    masked = [k for k in range(F_MAX) if np.isfinite(d[k]) and not obs["action_mask"][k]]
    assert masked, "the scene should have a reachable frontier outside the valid range"
    row = masked[0]
    goal = tuple(info["frontier_xy"][row])
    *_, after = env.step(row)
    assert not after["invalid_action"] and after["goal_xy"] == goal


def test_a_padded_row_falls_back_to_the_nearest_frontier(small_plan):
    env, obs, info = _env(small_plan)
    n = info["n_frontiers"]
    assert n < F_MAX
    *_, after = env.step(n)  # the first padded row
    assert after["invalid_action"] and after["goal_xy"] == tuple(info["frontier_xy"][0])


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda v: GreedyDistPolicy(dist_tol_m=v), "dist_tol_m"),
        (lambda v: GreedyInfoPolicy(info_tol=v), "info_tol"),
        (lambda v: NearestFrontierCostPolicy(potential_scale=v), "potential_scale"),
        (lambda v: NearestFrontierCostPolicy(gain_scale=v), "gain_scale"),
    ],
)
@pytest.mark.parametrize("value", [np.nan, np.inf, -1.0, "1", True])
def test_policy_parameters_must_be_finite_and_non_negative(make, field, value):
    with pytest.raises(ValueError, match=rf"{field} must be a finite number >= 0"):
        make(value)


# ------------------------------------------------------------------------------- start poses
def _walled_room() -> FloorPlan:
    """4 x 4 m: a 2 x 2 m room inside 1 m thick walls, and a free pocket cut off from it."""
    grid = np.full((80, 80), OCCUPIED, np.int8)
    grid[20:60, 20:60] = FREE  # the room (x, y 1..3 m)
    grid[2:18, 62:78] = FREE  # the pocket (x 3.1..3.9 m, y 0.1..0.9 m)
    return FloorPlan(grid, 0.05, (0.0, 0.0), (2.0, 2.0, 0.0), name="walled")


@pytest.mark.parametrize(
    ("start", "why"),
    [
        pytest.param((0.32, 0.32, 0.0), r"on an occupied cell \(6, 6\)", id="inside a thick wall"),
        pytest.param((3.5, 0.5, 0.0), r"on free cell \(10, 70\), cut off", id="cut-off pocket"),
        pytest.param((9.0, 2.0, 0.0), "outside the map", id="outside the map"),
    ],
)
def test_a_start_off_the_explorable_free_space_is_refused(start, why):
    env = ExplorationEnv(
        plan=_walled_room(), config=make_config(sensor="lidar", map_channels=False)
    )
    pose = re.escape(str(tuple(float(v) for v in start)))
    with pytest.raises(ValueError, match=rf"options\['start'\] {pose} is {why}.* plan 'walled'"):
        env.reset(seed=0, options={"start": start})
    env.reset(seed=0, options={"start": (2.0, 2.0, 0.5)})  # the room itself is fine
    assert env.start == (2.0, 2.0, 0.5)


@pytest.mark.parametrize("name", ["small-1", "slam-like-office"])
def test_plan_starts_and_seeded_random_starts_are_still_accepted(name):
    plan = load_map(data_dir() / "maps" / f"{name}.yaml")
    env = ExplorationEnv(plan=plan, config=make_config(sensor="lidar", map_channels=False))
    for episode in range(4):  # the plan's start, then seeded random ones
        pose = start_pose(plan, episode)
        _, info = env.reset(seed=episode, options={"start": pose})
        assert env.start == pytest.approx(pose, abs=1e-12) and info["coverage"] > 0
    env = ExplorationEnv(
        plan=plan, config=make_config(sensor="lidar", map_channels=False, random_start=True)
    )
    _, info = env.reset(seed=3)
    assert info["coverage"] > 0
