"""The greedy prior of the actor: at initialisation the deterministic policy is Greedy-Info."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cso_tutorial.cso.actor import ActorConfig
from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig
from cso_tutorial.cso.prior import greedy_info_rank
from cso_tutorial.exploration import ExplorationEnv, GreedyInfoPolicy, make_config
from cso_tutorial.exploration.observation import F_MAX, N_MAX, NODE_FEATURES
from cso_tutorial.exploration.scenes import scenes


def _obs(entropy, dist, valid):
    """One observation with frontiers of the given entropy features, robot distances and mask
    (the robot node is the first path node)."""
    n = len(entropy)
    nodes = np.zeros((1, N_MAX, len(NODE_FEATURES)), np.float32)
    nodes[0, :n, 4] = entropy
    nodes[0, F_MAX, 3] = 1.0
    edges = np.full((1, N_MAX, N_MAX), 1000.0, np.float32)
    edges[0, F_MAX, :n] = dist
    mask = np.zeros((1, F_MAX), np.int8)
    mask[0, :n] = valid
    return torch.as_tensor(nodes), torch.as_tensor(edges), torch.as_tensor(mask)


def test_the_rank_is_greedy_infos_order_on_a_hand_made_case():
    # Entropy first (largest), then distance (smallest), then the row; row 4 is not valid.
    nodes, edges, mask = _obs(
        [0.5, 0.9, 0.9, 0.2, 5.0, 0.9], [1.0, 3.0, 2.0, 0.5, 0.1, 2.0], [1, 1, 1, 1, 0, 1]
    )
    rank = greedy_info_rank(nodes, edges, mask)[0]
    assert rank[:6].tolist() == [-3.0, -2.0, 0.0, -4.0, -float(F_MAX), -1.0]
    assert (rank[6:] == -F_MAX).all()


def test_an_untrained_actor_with_the_prior_is_greedy_info_on_seeded_states():
    torch.manual_seed(0)
    agent = CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-info")))
    plain = CsoAgent(CsoAgentConfig())
    greedy = GreedyInfoPolicy()
    agree = disagree_plain = decisions = 0
    for scene in scenes("val")[:4]:
        for sensor in ("lidar", "depth"):
            env = ExplorationEnv(
                plan=scene.floorplan(),
                config=make_config(max_steps=300, map_channels=False, sensor=sensor),
            )
            obs, info = env.reset(seed=1)
            done = False
            while not done:
                a = greedy.select(obs, info)
                agree += agent.act(obs) == a
                disagree_plain += plain.act(obs) != a
                decisions += 1
                obs, _, term, trunc, info = env.step(a)
                done = term or trunc
    assert decisions > 50 and agree == decisions
    assert disagree_plain > 0  # without the prior an untrained actor is not Greedy-Info


def test_the_prior_is_checked_and_old_configs_load_without_it():
    with pytest.raises(ValueError, match="ActorConfig.prior must be one of greedy-info"):
        ActorConfig(prior="greedy-dist")
    with pytest.raises(ValueError, match="prior_scale must be > 0"):
        ActorConfig(prior="greedy-info", prior_scale=0.0)
    stored = CsoAgentConfig().to_dict()
    for key in ("prior", "prior_scale"):
        del stored["actor"][key]  # a checkpoint written before the prior existed
    assert CsoAgentConfig.from_dict(stored).actor.prior is None


def test_the_distance_rank_is_greedy_dists_order_on_a_hand_made_case():
    from cso_tutorial.cso.prior import greedy_dist_rank

    # Distance first (smallest), then entropy (largest), then the row; row 4 is not valid.
    nodes, edges, mask = _obs(
        [0.5, 0.9, 0.3, 0.2, 5.0, 0.9], [1.0, 2.0, 2.0, 0.5, 0.1, 2.0], [1, 1, 1, 1, 0, 1]
    )
    rank = greedy_dist_rank(nodes, edges, mask)[0]
    assert rank[:6].tolist() == [-1.0, -2.0, -4.0, 0.0, -float(F_MAX), -3.0]


def test_the_learned_blend_starts_at_greedy_info():
    torch.manual_seed(0)
    agent = CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-mix")))
    assert agent.actor.prior_weights.tolist() == [2.0, 0.0]
    greedy = GreedyInfoPolicy()
    env = ExplorationEnv(
        plan=scenes("val")[1].floorplan(),
        config=make_config(max_steps=300, map_channels=False, sensor="depth"),
    )
    obs, info = env.reset(seed=2)
    decisions, done = 0, False
    while not done:
        a = greedy.select(obs, info)
        assert agent.act(obs) == a
        decisions += 1
        obs, _, term, trunc, info = env.step(a)
        done = term or trunc
    assert decisions > 5
