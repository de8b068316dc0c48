"""The exploration env's rewards: the explored-area reward and the time-to-coverage reward."""

from __future__ import annotations

import pytest

from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy
from cso_tutorial.exploration.env import REWARDS
from cso_tutorial.world import generate_floorplan


def _episode(reward: str, sensor: str = "lidar"):
    plan = generate_floorplan("small", 300)
    env = ExplorationEnv(
        plan=plan, config=make_config(reward=reward, map_channels=False, sensor=sensor)
    )
    policy = make_policy("greedy-info")
    obs, info = env.reset(seed=0)
    rewards, steps, done = [], [0], False
    while not done:
        obs, r, term, trunc, info = env.step(policy.select(obs, info))
        rewards.append(r)
        steps.append(info["steps"])
        done = term or trunc
    return rewards, steps, info


@pytest.mark.parametrize("sensor", ["lidar", "depth"])
def test_the_time_reward_is_minus_the_local_steps_over_k(sensor):
    rewards, steps, info = _episode("time", sensor)
    k = make_config(sensor="lidar").local_steps
    assert rewards == [-(b - a) / k for a, b in zip(steps, steps[1:], strict=False)]
    assert sum(rewards) == pytest.approx(-info["steps"] / k)


def test_the_reward_changes_nothing_but_the_reward():
    area, steps_a, info_a = _episode("area")
    time, steps_t, info_t = _episode("time")
    assert steps_a == steps_t and info_a["coverage"] == info_t["coverage"]
    assert all(r >= -1.0 for r in time) and any(r > 0 for r in area)


def test_the_reward_name_is_checked():
    assert REWARDS == ("area", "time")
    with pytest.raises(ValueError, match="ExplorationConfig.reward must be one of area, time"):
        make_config(sensor="lidar", reward="coverage")
