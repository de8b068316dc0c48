"""The shipped CSO checkpoint behind the policy registry: loads, stays valid, beats Random."""

from __future__ import annotations

import numpy as np
import pytest

from cso_tutorial.cso.policy import CsoPolicy, default_checkpoint
from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy, run_episode
from cso_tutorial.exploration.scenes import scenes


def test_registry_builds_the_shipped_policy():
    policy = make_policy("cso", seed=0)
    assert isinstance(policy, CsoPolicy)
    assert policy.checkpoint == default_checkpoint()
    assert policy.config["format"] == 1 and policy.config["command"].startswith("python -m")
    with pytest.raises(FileNotFoundError, match="train-cso"):
        CsoPolicy(checkpoint=default_checkpoint() / "missing")


def _auc(result, budget: int) -> float:
    """Mean coverage over the budget's local steps (the final coverage held after the end)."""
    c = result.coverage[: budget + 1]
    return float(np.mean(np.r_[c, np.full(budget + 1 - len(c), c[-1])]))


def test_shipped_policy_beats_random_on_test_scenes_at_a_fixed_budget():
    large = [s for s in scenes("test") if s.category == "large"][:2]
    for scene in large:
        env = ExplorationEnv(
            plan=scene.floorplan(),
            config=make_config(sensor="lidar", max_steps=300, map_channels=False),
        )
        cso = run_episode(env, make_policy("cso", seed=0), seed=0)
        rnd = run_episode(env, make_policy("random", seed=0), seed=0)
        assert cso.final_coverage > rnd.final_coverage + 0.05, (
            scene,
            cso.final_coverage,
            rnd.final_coverage,
        )
        assert _auc(cso, 300) > _auc(rnd, 300), scene
        again = run_episode(env, make_policy("cso", seed=0), seed=0)  # deterministic
        assert np.array_equal(again.coverage, cso.coverage)
