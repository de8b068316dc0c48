"""The navigation envs' structure: one base class, two thin subclasses, an Outcome per step.

Each outcome is provoked by a scripted episode whose end is known by geometry (standing still,
driving away from the goal, driving into a wall, steering at the goal), and ``info["outcome"]``
must agree with gymnasium's ``terminated``/``truncated`` and with the boolean keys the evaluator
reads.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import cso_tutorial.navigation as nav
from cso_tutorial.navigation import Outcome

STOP = np.array([-1.0, 0.0], dtype=np.float32)
FULL_AHEAD = np.array([1.0, 0.0], dtype=np.float32)
SPIN = np.array([-1.0, 1.0], dtype=np.float32)


def _check_info(info, terminated, truncated):
    outcome = info["outcome"]
    assert isinstance(outcome, Outcome)
    assert outcome.terminated == terminated and outcome.truncated == truncated
    assert info["success"] == info["is_success"] == (outcome is Outcome.SUCCESS)
    assert info["collision"] == (outcome is Outcome.COLLISION)
    assert info["out_of_range"] == (outcome is Outcome.OUT_OF_RANGE)
    return outcome


def test_both_envs_are_thin_subclasses_of_one_base():
    assert issubclass(nav.ShortRangeNavEnv, nav.ShortRangeNavBase)
    assert issubclass(nav.ShortRangeNavSimpleEnv, nav.ShortRangeNavBase)
    assert not issubclass(nav.ShortRangeNavSimpleEnv, nav.ShortRangeNavEnv)
    for cls in (nav.ShortRangeNavEnv, nav.ShortRangeNavSimpleEnv):
        assert "step" not in vars(cls) and "reset" not in vars(cls)  # shared, not overridden
        for hook in ("_make_world", "_sample_episode", "_observe"):
            assert hook in vars(cls), f"{cls.__name__} must override {hook}"
        doc = cls.__doc__
        for section in (
            "Description",
            "Action Space",
            "Observation Space",
            "Rewards",
            "Starting State",
            "Episode End",
            "Arguments",
        ):
            assert f"## {section}" in doc, f"{cls.__name__}: no {section} section"
    params = inspect.signature(nav.ShortRangeNavBase.episode_info).parameters
    assert params["beam_collision"].kind is inspect.Parameter.KEYWORD_ONLY
    assert params["contact"].kind is inspect.Parameter.KEYWORD_ONLY


def test_outcome_members_split_terminated_and_truncated():
    assert {o for o in Outcome if o.terminated} == {
        Outcome.SUCCESS,
        Outcome.COLLISION,
        Outcome.OUT_OF_RANGE,
    }
    assert {o for o in Outcome if o.truncated} == {Outcome.TIMEOUT}
    assert not Outcome.RUNNING.terminated and not Outcome.RUNNING.truncated


def test_reset_is_running_and_standing_still_times_out():
    env = nav.ShortRangeNavEnv(max_episode_steps=10)
    _, info = env.reset(seed=0)
    assert _check_info(info, False, False) is Outcome.RUNNING
    for k in range(1, 11):
        _, _, term, trunc, info = env.step(STOP)  # the goal is >= 1 m away: never reached
        want = Outcome.TIMEOUT if k == 10 else Outcome.RUNNING
        assert _check_info(info, term, trunc) is want


def test_driving_away_from_the_goal_is_out_of_range():
    env = nav.ShortRangeNavSimpleEnv()
    obs, _ = env.reset(seed=1)
    while abs(obs[1]) < 0.95:  # turn until the goal is behind
        obs, *_ = env.step(SPIN)
    for _ in range(200):
        obs, _, term, trunc, info = env.step(FULL_AHEAD)
        if term or trunc:
            break
    assert _check_info(info, term, trunc) is Outcome.OUT_OF_RANGE
    # by geometry: more than RANGE_MARGIN farther than at the start
    x, y, _ = env.world.pose
    d = math.hypot(env.goal[0] - x, env.goal[1] - y)
    assert d > info["start_distance"] + env.RANGE_MARGIN


def test_driving_into_a_wall_is_a_collision():
    env = nav.ShortRangeNavEnv()
    for seed in range(20):
        env.reset(seed=seed)
        for _ in range(300):
            _, r, term, trunc, info = env.step(FULL_AHEAD)
            if term or trunc:
                break
        if info["collision"]:
            break
    assert _check_info(info, term, trunc) is Outcome.COLLISION and r == -1.0
    # by geometry: a beam shorter than the collision range, or the simulator's contact
    assert min(env.world.scan().ranges) < nav.COLLISION_RANGE or info["contact"]


@pytest.mark.parametrize("env_cls", [nav.ShortRangeNavEnv, nav.ShortRangeNavSimpleEnv])
def test_steering_at_the_goal_is_a_success(env_cls):
    env = env_cls()
    policy = nav.GapFollower()
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        policy.reset()
        for _ in range(env.max_episode_steps):
            obs, r, term, trunc, info = env.step(policy.predict(obs)[0])
            if term or trunc:
                break
        if info["success"]:
            break
    assert _check_info(info, term, trunc) is Outcome.SUCCESS and r == 1.0
    x, y, _ = env.world.pose
    assert math.hypot(env.goal[0] - x, env.goal[1] - y) < nav.GOAL_RADIUS


def test_episode_result_outcome():
    env = nav.ShortRangeNavEnv(max_episode_steps=5)
    result = nav.run_episode(env, nav.GapFollower(), seed=0)
    assert result.timeout and result.outcome is Outcome.TIMEOUT
