"""Tests of the CSO learned policy's parts: masks, GAE, graph, actor, critic, checkpoints."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from cso_tutorial.cso.actor import GraphActor
from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig, MlpAgent
from cso_tutorial.cso.checkpoint import AGENT_FILE, CONFIG_FILE, load_agent, save_checkpoint
from cso_tutorial.cso.critic import CnnCritic, CriticConfig
from cso_tutorial.cso.graph import graph_from_obs, synthetic_observation
from cso_tutorial.cso.masks import MaskedCategorical
from cso_tutorial.cso.ppo import PPOConfig, RolloutBuffer, compute_gae, make_optimizer, ppo_update
from cso_tutorial.exploration.observation import UNREACHABLE_M, valid_distance_mask

SMALL_CRITIC = CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8))


def _batch(observations: list[dict]) -> dict[str, np.ndarray]:
    return {k: np.stack([o[k] for o in observations]) for k in observations[0]}


# ---------------------------------------------------------------------------------------- GAE


def test_gae_matches_hand_computed_case():
    # gamma 0.9, lambda 0.8; the episode ends after step 1, so step 0 cannot see step 2.
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.5], [1.0], [1.5]])
    dones = torch.tensor([[0.0], [1.0], [0.0]])
    adv, ret = compute_gae(rewards, values, dones, torch.tensor([2.0]), 0.9, 0.8)
    # t=2: 3 + 0.9*2 - 1.5 = 3.3; t=1: 2 - 1 = 1 (done); t=0: (1 + 0.9*1 - 0.5) + 0.72*1 = 2.12
    assert torch.allclose(adv[:, 0], torch.tensor([2.12, 1.0, 3.3]))
    assert torch.allclose(ret[:, 0], torch.tensor([2.62, 2.0, 4.8]))


def test_gae_with_per_transition_discounts():
    # Semi-MDP: step 0 lasted 2 time steps (discount 0.5**2), step 1 one (0.5); lambda 1.
    rewards = torch.tensor([[1.0], [1.0]])
    values = torch.zeros(2, 1)
    adv, _ = compute_gae(
        rewards, values, torch.zeros(2, 1), torch.tensor([4.0]), torch.tensor([[0.25], [0.5]]), 1.0
    )
    assert torch.allclose(adv[:, 0], torch.tensor([1.0 + 0.25 * (1.0 + 0.5 * 4.0), 3.0]))
    same, _ = compute_gae(
        rewards, values, torch.zeros(2, 1), torch.tensor([4.0]), torch.full((2, 1), 0.9), 0.7
    )
    ref, _ = compute_gae(rewards, values, torch.zeros(2, 1), torch.tensor([4.0]), 0.9, 0.7)
    assert torch.allclose(same, ref)


def test_gae_lambda_one_is_discounted_return_minus_value():
    rng = np.random.default_rng(3)
    r = torch.tensor(rng.normal(size=(6, 2)), dtype=torch.float32)
    v = torch.tensor(rng.normal(size=(6, 2)), dtype=torch.float32)
    dones = torch.zeros(6, 2)
    nv = torch.tensor([0.7, -0.3])
    adv, _ = compute_gae(r, v, dones, nv, 0.95, 1.0)
    g = nv.clone()
    for t in reversed(range(6)):
        g = r[t] + 0.95 * g
        assert torch.allclose(adv[t], g - v[t], atol=1e-5)


# -------------------------------------------------------------------------------------- masks


def test_valid_distance_mask_exact():
    d = np.array([4.0, 2.0, np.inf, 5.5, UNREACHABLE_M, 3.0])
    assert valid_distance_mask(d, 1.5).tolist() == [False, True, False, False, False, True]
    assert valid_distance_mask(d, np.inf).tolist() == [True, True, False, True, False, True]
    assert not valid_distance_mask(np.array([np.inf, 1e3]), 2.0).any()
    with pytest.raises(ValueError, match="delta_m"):
        valid_distance_mask(d, -1.0)


def test_mask_never_empty_while_a_frontier_is_reachable():
    rng = np.random.default_rng(0)
    for _ in range(500):
        n = int(rng.integers(1, 40))
        d = rng.uniform(0.0, 30.0, size=n)
        d[rng.random(n) < 0.4] = rng.choice([np.inf, UNREACHABLE_M, 2e3])
        mask = valid_distance_mask(d, float(rng.uniform(0.0, 10.0)))
        reachable = np.isfinite(d) & (d < UNREACHABLE_M)
        assert mask.any() == reachable.any()
        assert not (mask & ~reachable).any()
        if reachable.any():
            assert mask[np.flatnonzero(reachable)[np.argmin(d[reachable])]]


def test_masked_categorical_never_samples_invalid():
    gen = torch.Generator().manual_seed(0)
    logits = torch.randn(64, 20, generator=gen) * 5
    mask = torch.rand(64, 20, generator=gen) < 0.2
    mask[torch.arange(64), torch.randint(0, 20, (64,), generator=gen)] = True
    dist = MaskedCategorical(logits, mask)
    for _ in range(200):
        a = dist.sample(gen)
        assert mask.gather(1, a[:, None]).all()
    assert torch.allclose(dist.probs.sum(-1), torch.ones(64))
    assert (dist.probs[~mask] == 0).all()
    assert mask.gather(1, dist.mode()[:, None]).all()


def test_masked_categorical_entropy_and_gradients():
    logits = torch.zeros(2, 5, requires_grad=True)
    mask = torch.tensor([[1, 1, 0, 0, 1], [0, 0, 0, 1, 0]], dtype=torch.bool)
    dist = MaskedCategorical(logits, mask)
    assert torch.allclose(dist.entropy(), torch.tensor([np.log(3.0), 0.0], dtype=torch.float32))
    (dist.entropy().sum() + dist.log_prob(torch.tensor([0, 3])).sum()).backward()
    assert torch.isfinite(logits.grad).all()
    assert (logits.grad[~mask] == 0).all()


def test_masked_categorical_rejects_empty_row():
    with pytest.raises(ValueError, match="no valid action"):
        MaskedCategorical(torch.zeros(2, 3), torch.tensor([[1, 0, 0], [0, 0, 0]]))


# ------------------------------------------------------------------------- graph, actor, critic


@pytest.mark.parametrize("n_frontiers", [1, 7, 64])
def test_actor_scores_one_per_frontier_slot(n_frontiers):
    rng = np.random.default_rng(n_frontiers)
    obs = synthetic_observation(n_frontiers, 5, rng)
    graph = graph_from_obs(obs)
    assert graph.nodes.shape == (1, 96, 5) and graph.edges.shape == (1, 96, 96)
    scores = GraphActor()(graph)
    assert scores.shape == (1, 64)
    dist = MaskedCategorical(scores, graph.action_mask)
    a = dist.sample(torch.Generator().manual_seed(0))
    assert obs["action_mask"][int(a)] == 1
    if n_frontiers == 1:
        assert int(a) == 0 and torch.isclose(dist.probs[0, 0], torch.tensor(1.0))


def test_actor_scores_do_not_depend_on_batch_padding():
    rng = np.random.default_rng(1)
    observations = [synthetic_observation(n, p, rng) for n, p in [(1, 1), (12, 30), (40, 3)]]
    actor = GraphActor().eval()
    with torch.no_grad():
        batched = actor(graph_from_obs(_batch(observations)))
        for k, obs in enumerate(observations):
            single = actor(graph_from_obs(obs))[0]
            n = int(obs["node_mask"][:64].sum())
            assert torch.allclose(batched[k, :n], single[:n], atol=1e-5)


def test_graph_rejects_bad_observation():
    obs = synthetic_observation(3, 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="lacks key"):
        graph_from_obs({k: v for k, v in obs.items() if k != "edges"})
    with pytest.raises(ValueError, match="edges"):
        graph_from_obs({**obs, "edges": obs["edges"][:5]})
    bad = dict(obs, action_mask=obs["action_mask"].copy())
    bad["action_mask"][10] = 1  # no frontier node in slot 10
    with pytest.raises(ValueError, match="node_mask is 0"):
        graph_from_obs(bad)


def _hand_made_maps() -> tuple[torch.Tensor, torch.Tensor]:
    """A full (1, 6, 480, 480) map of known blocks and its 4x4 max-pool, written out by hand."""
    full = torch.zeros(1, 6, 480, 480)
    pooled = torch.zeros(1, 6, 120, 120)
    full[0, 0, 3, 3] = 1.0  # the last cell of the first block
    pooled[0, 0, 0, 0] = 1.0
    full[0, 1, 477, 476], full[0, 1, 479, 479] = 0.25, 0.75  # two values in the last block: max
    pooled[0, 1, 119, 119] = 0.75
    full[0, 2, 100:140, 200:240] = 1.0  # a 40 x 40 square on block edges: 10 x 10 blocks
    pooled[0, 2, 25:35, 50:60] = 1.0
    full[0, 3, 6, :] = 0.5  # one row inside block row 1
    pooled[0, 3, 1, :] = 0.5
    full[0, 4, 1::4, 2::4] = 1.0  # one cell in every block
    pooled[0, 4] = 1.0
    full[0, 5, 8:11, 0:5] = 0.3  # rows 8-10 (block row 2), columns 0-4 (block columns 0 and 1)
    pooled[0, 5, 2, 0:2] = 0.3
    return full, pooled


def test_critic_max_pools_a_full_map_by_four():
    critic = CnnCritic(SMALL_CRITIC)
    seen = []
    critic.conv.register_forward_pre_hook(lambda module, args: seen.append(args[0].clone()))
    full, pooled = _hand_made_maps()
    with torch.no_grad():
        v_full = critic(full)
        v_pooled = critic(pooled)  # already pooled: passes straight through
    assert torch.equal(seen[0], pooled), "the full map is not the hand-made 4x4 max-pool"
    assert torch.equal(seen[1], pooled)
    assert v_full.shape == (1,) and torch.equal(v_full, v_pooled)
    with pytest.raises(ValueError, match="side must be"):
        critic(torch.rand(1, 6, 100, 100))
    with pytest.raises(ValueError, match="critic input"):
        critic(torch.rand(1, 5, 120, 120))


def test_critic_default_is_neuralcomapping_size():
    critic = CnnCritic()
    assert critic.head[0].in_features == 15 * 15 * 16
    assert [m.out_channels for m in critic.conv if isinstance(m, torch.nn.Conv2d)] == [
        64,
        128,
        128,
        64,
        16,
    ]


# ---------------------------------------------------------------------------------- PPO update


@pytest.fixture
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny tensors: threads only add overhead on a shared machine
    yield
    torch.set_num_threads(n)


def test_ppo_update_on_graph_rollout_stays_valid_and_improves_value(one_thread):
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    agent = CsoAgent(CsoAgentConfig(critic=SMALL_CRITIC))
    config = PPOConfig(update_epochs=4, num_minibatches=2, learning_rate=3e-3, anneal_lr=False)
    opt = make_optimizer(agent, config)
    assert [g["lr"] for g in opt.param_groups] == [3e-3, 3e-3 * config.critic_lr_scale]
    buffer = RolloutBuffer()
    gen = torch.Generator().manual_seed(0)
    for t in range(16):
        obs = synthetic_observation(int(rng.integers(1, 10)), 3, rng)
        obs["map"][:] = rng.random((6, 120, 120)) < 0.1
        tobs = {k: torch.as_tensor(v)[None] for k, v in obs.items()}
        with torch.no_grad():
            a, lp, _, v = agent.get_action_and_value(tobs, generator=gen)
        assert obs["action_mask"][int(a)] == 1
        buffer.add(tobs, a, lp, torch.tensor([1.0]), torch.tensor([float(t == 15)]), v)
    rollout = buffer.stacked()  # (T=16, E=1, ...)
    assert rollout["obs"]["nodes"].shape == (16, 1, 96, 5)
    stats = [
        ppo_update(agent, opt, rollout, torch.tensor([0.0]), config, generator=gen)
        for _ in range(5)
    ]
    assert all(np.isfinite(s["approx_kl"]) and s["approx_kl"] >= -1e-6 for s in stats)
    assert stats[-1]["value_loss"] < stats[0]["value_loss"]


def test_mlp_agent_interface():
    agent = MlpAgent(4, 2)
    a, lp, ent, v = agent.get_action_and_value(torch.zeros(3, 4))
    assert a.shape == lp.shape == ent.shape == v.shape == (3,)


# --------------------------------------------------------------------------------- checkpoints


def test_checkpoint_round_trip(tmp_path):
    torch.manual_seed(1)
    agent = CsoAgent(CsoAgentConfig(critic=SMALL_CRITIC))
    save_checkpoint(tmp_path, agent, extra={"command": "test"})
    loaded, config = load_agent(tmp_path)
    assert config["command"] == "test"
    assert loaded.config == agent.config
    obs = synthetic_observation(9, 4, np.random.default_rng(2))
    obs["map"][:] = np.random.default_rng(3).random((6, 120, 120))
    tobs = {k: torch.as_tensor(v)[None] for k, v in obs.items()}
    with torch.no_grad():
        assert torch.equal(agent.actor(graph_from_obs(obs)), loaded.actor(graph_from_obs(obs)))
        assert torch.equal(agent.get_value(tobs), loaded.get_value(tobs))
    assert agent.act(obs) == loaded.act(obs)


def test_checkpoint_errors_are_clear(tmp_path):
    agent = CsoAgent(CsoAgentConfig(critic=SMALL_CRITIC))
    with pytest.raises(FileNotFoundError, match="config.json"):
        load_agent(tmp_path / "nowhere")
    save_checkpoint(tmp_path, agent)

    # Architecture in the JSON does not match the weights.
    config = json.loads((tmp_path / CONFIG_FILE).read_text())
    config["agent"]["critic"]["widths"] = [4, 8, 8, 4, 3]
    (tmp_path / CONFIG_FILE).write_text(json.dumps(config))
    with pytest.raises(ValueError, match="do not match"):
        load_agent(tmp_path)

    # Unknown format and broken JSON.
    config["format"] = 99
    (tmp_path / CONFIG_FILE).write_text(json.dumps(config))
    with pytest.raises(ValueError, match="'format' must be 1"):
        load_agent(tmp_path)
    (tmp_path / CONFIG_FILE).write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_agent(tmp_path)

    # Corrupt weights file.
    save_checkpoint(tmp_path, agent)
    (tmp_path / AGENT_FILE).write_bytes(b"\x00garbage" * 10)
    with pytest.raises(ValueError, match="agent.pt: not a readable torch state dict"):
        load_agent(tmp_path)


# -------------------------------------------------------------------------------------- scenes


def test_scene_splits_are_disjoint_in_seed_proportions():
    from cso_tutorial.exploration.scenes import scenes

    splits = {s: scenes(s) for s in ("train", "val", "test")}
    assert len(splits["train"]) == 61 and len(splits["test"]) == 29 and len(splits["val"]) == 29
    counts = {c: sum(s.category == c for s in splits["test"]) for c in ("small", "middle")}
    assert counts == {"small": 4, "middle": 12}
    keys = [{(s.category, s.seed) for s in v} for v in splits.values()]
    assert not (keys[0] & keys[1]) and not (keys[0] & keys[2]) and not (keys[1] & keys[2])
    with pytest.raises(ValueError, match="split must be"):
        scenes("training")


def test_every_split_scene_has_its_size_category():
    from cso_tutorial.exploration.scenes import scenes

    for split in ("train", "val", "test"):
        for scene in scenes(split):
            assert scene.floorplan().size_category == scene.category, scene


def test_env_mask_is_never_empty_while_a_frontier_is_reachable():
    from cso_tutorial.exploration import ExplorationEnv, make_config

    env = ExplorationEnv(
        category="middle", map_seed=5, config=make_config(sensor="lidar", map_channels=False)
    )
    obs, info = env.reset(seed=0)
    agent = CsoAgent(CsoAgentConfig(critic=SMALL_CRITIC))
    gen = torch.Generator().manual_seed(0)
    checked_a_choice = 0
    for _ in range(12):
        reachable = np.isfinite(info["frontier_distance_m"])
        assert obs["action_mask"].any() == reachable.any()
        # The definition, frontier by frontier: reachable and D_f <= D_min + delta.
        n, delta = info["n_frontiers"], env.config.delta_m
        d = [float(x) for x in info["frontier_distance_m"][:n]]
        ok = [math.isfinite(x) and x < UNREACHABLE_M for x in d]
        d_min = min((x for x, r in zip(d, ok, strict=True) if r), default=math.inf)
        expected = [r and x <= d_min + delta for x, r in zip(d, ok, strict=True)]
        assert obs["action_mask"][:n].astype(bool).tolist() == expected
        assert not obs["action_mask"][n:].any()
        checked_a_choice += sum(ok) > sum(expected)  # a reachable frontier left out by delta
        if not reachable.any():
            break
        action = agent.act(obs, deterministic=False, generator=gen)
        assert obs["action_mask"][action] == 1
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert checked_a_choice, "no state where delta left a reachable frontier out"


def test_the_training_plot_gives_the_validation_score_its_own_panel():
    import matplotlib.pyplot as plt

    from cso_tutorial.cso.plots import plot_training_log

    n = 6
    log = {
        k: np.linspace(0.0, 1.0, n)
        for k in (
            "update",
            "mean_return",
            "mean_coverage",
            "policy_loss",
            "value_loss",
            "approx_kl",
            "clipfrac",
            "explained_variance",
        )
    }
    log["val_auc"] = np.array([np.nan, 0.5, np.nan, 0.6, np.nan, 0.7])
    axes = plot_training_log(log)
    assert len(axes) == 5
    assert [line.get_label() for line in axes[3].get_lines()] == ["explained variance"]
    np.testing.assert_array_equal(axes[4].get_lines()[0].get_ydata(), [0.5, 0.6, 0.7])
    del log["val_auc"]
    assert len(plot_training_log(log)) == 4
    plt.close("all")


def test_channels_last_critic_matches_the_plain_layout():
    """The critic runs its convolutions channels-last (faster on CPU); the values are those of the
    same weights in the plain layout, to float rounding."""
    import torch

    from cso_tutorial.cso.critic import CnnCritic, CriticConfig

    torch.manual_seed(0)
    critic = CnnCritic(CriticConfig(widths=(8, 16, 16, 16, 4), hidden=(32, 16)))
    maps = (torch.rand(3, 6, 120, 120) > 0.6).float()
    plain = maps.contiguous()
    h = plain
    for layer in critic.conv:
        if isinstance(layer, torch.nn.Conv2d):
            h = torch.nn.functional.conv2d(
                h, layer.weight.contiguous(), layer.bias, layer.stride, layer.padding
            )
        else:
            h = layer(h)
    expected = critic.head(h).squeeze(-1)
    with torch.no_grad():
        assert torch.allclose(critic(maps), expected, atol=1e-6, rtol=1e-5)


def test_factored_edge_path_is_the_plain_layers_on_the_edge_embeddings():
    """GraphActor folds the edge encoder's last layer into each message-passing layer
    (forward_factored) instead of forming the (B, N, N, D) edge embeddings; scores and gradients
    are those of the plain layers on the embeddings, to float rounding."""
    from cso_tutorial.cso.actor import EDGE_CLIP_M, EDGE_SCALE_M

    torch.manual_seed(0)
    rng = np.random.default_rng(3)
    observations = [synthetic_observation(n, p, rng) for n, p in [(3, 2), (20, 11), (9, 30)]]
    graph = graph_from_obs(_batch(observations))
    actor = GraphActor()
    for p in actor.parameters():  # no zero-initialised layer: every term counts
        torch.nn.init.normal_(p, std=0.3)

    def plain(graph):
        g = graph.compact()
        h = actor.node_encoder(g.nodes)
        dist = g.edges.clamp(0.0, EDGE_CLIP_M) / EDGE_SCALE_M
        e = actor.edge_encoder(dist.unsqueeze(-1))
        for layer in actor.layers:
            h = layer(h, e, g.node_mask)
        scores = h.new_zeros(g.batch_size, g.num_actions)
        scores[:, g.frontier_slot] = actor.score(h[:, g.frontier_col]).squeeze(-1)
        return scores

    weights = torch.randn(graph.batch_size, graph.num_actions)
    grads = []
    for forward in (plain, actor):
        actor.zero_grad()
        scores = forward(graph)
        (scores * weights).sum().backward()
        grads.append((scores.detach(), [p.grad.clone() for p in actor.parameters()]))
    (s_plain, g_plain), (s_fact, g_fact) = grads
    assert torch.allclose(s_fact, s_plain, atol=1e-5, rtol=1e-5)
    for a, b in zip(g_fact, g_plain, strict=True):
        assert torch.allclose(a, b, atol=1e-4, rtol=1e-4)


def test_reference_logits_are_the_reference_policy_of_each_sample():
    """The KL penalty's reference logits, computed once per update in size-sorted chunks, are
    each sample's own reference distribution."""
    from cso_tutorial.cso.ppo import reference_logits

    torch.manual_seed(0)
    rng = np.random.default_rng(5)
    sizes_np = [(2, 1), (30, 5), (7, 20), (1, 1), (50, 30)]
    observations = [synthetic_observation(n, p, rng) for n, p in sizes_np]
    obs = {k: torch.as_tensor(v) for k, v in _batch(observations).items()}
    agent = CsoAgent(CsoAgentConfig(critic=SMALL_CRITIC))
    sizes = obs["node_mask"].sum(-1)
    with torch.no_grad():
        chunked = reference_logits(agent, obs, 2, sizes)
        for k in range(len(observations)):
            single = agent.distribution({key: v[k : k + 1] for key, v in obs.items()}).logits
            valid = obs["action_mask"][k].bool()
            assert torch.allclose(chunked[k][valid], single[0][valid], atol=1e-5)
            assert (chunked[k][~valid] == single[0][~valid]).all()


def test_deferred_critic_epochs_give_the_combined_update():
    """With gradients clipped per network, the actor's side of a PPO update now and the critic's
    epochs later (what train-cso runs beside the next episodes) give exactly the weights, the
    optimiser state and the statistics of the combined update."""
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rng = np.random.default_rng(7)
    observations = [synthetic_observation(int(rng.integers(1, 30)), 4, rng) for _ in range(12)]
    obs = {k: torch.as_tensor(v) for k, v in _batch(observations).items()}
    obs["map"] = (torch.rand(12, 6, 120, 120) > 0.7).float()
    agent = CsoAgent(CsoAgentConfig(critic=SMALL_CRITIC))
    with torch.no_grad():
        actions = agent.distribution(obs).sample(torch.Generator().manual_seed(1))
        logprobs = agent.distribution(obs).log_prob(actions)
        values = agent.get_value(obs)
    rollout = {
        "obs": {k: v[:, None] for k, v in obs.items()},
        "actions": actions[:, None],
        "logprobs": logprobs[:, None],
        "rewards": torch.randn(12, 1),
        "dones": torch.zeros(12, 1),
        "values": values[:, None],
    }
    config = PPOConfig(update_epochs=3, num_minibatches=3, clip_grad_per_network=True)
    runs = []
    for defer in (False, True):
        twin = CsoAgent(CsoAgentConfig(critic=SMALL_CRITIC))
        twin.load_state_dict(agent.state_dict())
        opt = make_optimizer(twin, config)
        gen = torch.Generator().manual_seed(2)
        out = ppo_update(
            twin, opt, rollout, torch.zeros(1), config, generator=gen, defer_critic=defer
        )
        if defer:
            stats, critic = out
            opt.param_groups[0]["lr"] = 123.0  # the critic epochs use the update's own rates
            stats.update(critic.run(twin, opt))
            opt.param_groups[0]["lr"] = config.learning_rate
        else:
            stats = out
        runs.append((twin.state_dict(), opt.state_dict(), stats))
    (w0, o0, s0), (w1, o1, s1) = runs
    assert s0 == s1 and list(w0) == list(w1)
    assert all(torch.equal(w0[k], w1[k]) for k in w0)
    for k, state in o0["state"].items():
        assert all(torch.equal(state[n], o1["state"][k][n]) for n in state)
    with pytest.raises(ValueError, match="clip_grad_per_network"):
        ppo_update(
            agent,
            make_optimizer(agent, PPOConfig()),
            rollout,
            torch.zeros(1),
            PPOConfig(),
            defer_critic=True,
        )
