"""ARiADNE: the viewpoint graph, valid decisions, checkpoints, a training run, bad arguments.

Tiny networks and budgets throughout (a training run is 2 episodes of 60 local steps); no test
needs a trained policy: validity and reproducibility hold for any weights.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from cso_tutorial.cso.ariadne import (
    KIND,
    AriadneAgent,
    AriadneAgentConfig,
    AriadnePolicy,
    GraphConfig,
    build_viewpoint_graph,
    frontier_cells,
    graph_obs,
    load_ariadne,
    make_ariadne_policy,
    train_ariadne,
    viewpoint_to_frontier_row,
)
from cso_tutorial.cso.comparators import save_comparator
from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy
from cso_tutorial.exploration.observation import F_MAX
from cso_tutorial.exploration.policies import POLICIES
from cso_tutorial.exploration.scenes import scenes

TINY = AriadneAgentConfig(hidden=16, heads=2, layers=1, critic_layers=1)
TRAIN = dict(episodes_per_update=1, max_local_steps=60)


def _known_map(pose=(2.05, 1.05)):
    """2 m x 4 m at 10 cm: columns 0-29 known, 30-39 unknown, a full wall at column 15."""
    trav = np.zeros((20, 40), bool)
    trav[:, :30] = True
    trav[:, 15] = False  # known occupied: neither traversable nor unknown
    unknown = np.zeros((20, 40), bool)
    unknown[:, 30:] = True
    return dict(
        pose=(*pose, 0.0),
        traversable=trav,
        unknown=unknown,
        origin=(0.0, 0.0),
        resolution=0.1,
        r_info_m=1.0,
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    torch.set_num_threads(1)
    return train_ariadne(2, 0, tmp_path_factory.mktemp("ariadne") / "run", agent=TINY, **TRAIN)


def _states(category: str, names: tuple[str, ...], decisions: int, max_steps: int):
    out = []
    for scene in scenes("val", (category,)):
        if scene.name not in names:
            continue
        env = ExplorationEnv(
            plan=scene.floorplan(), config=make_config(sensor="lidar", max_steps=max_steps)
        )
        obs, info = env.reset(seed=1)
        teacher = make_policy("greedy-info")
        for _ in range(decisions):
            if not obs["action_mask"].any():
                break
            out.append((obs, info))
            obs, _, terminated, truncated, info = env.step(teacher.act(obs, info)[0])
            if terminated or truncated:
                break
    return out


@pytest.fixture(scope="module")
def states():
    return _states("small", ("small-200", "small-203"), 4, 200)


# ------------------------------------------------------------------------------------------
# The viewpoint graph


def test_viewpoint_graph_of_a_hand_made_map():
    km = _known_map()
    g = build_viewpoint_graph(km)
    # Lattice every 10 cells from cell 5: (5|15, 5|15|25|35); column 15 is the wall, 35 unknown.
    expected = [[2.05, 1.05], [2.55, 0.55], [2.55, 1.55], [0.55, 0.55], [0.55, 1.55]]
    assert g.xy == pytest.approx(np.array(expected), abs=1e-9)
    # Frontier: column 29 (x = 2.95); within 1 m: rows 0-14 / 6-19 / 6-14; the wall hides it.
    assert frontier_cells(km["traversable"], km["unknown"]).sum() == 20
    assert g.utility.tolist() == [9, 15, 14, 0, 0]
    assert g.edges() == {(0, 1), (0, 2), (1, 2), (3, 4)}
    assert g.guidepost.tolist() == [True, False, False, False, False]
    far = build_viewpoint_graph(km, GraphConfig(sensor_range_m=10.0))
    assert far.utility.tolist() == [20, 20, 20, 0, 0]  # line of sight, not range, stops it
    # No node in an unknown or occupied cell; every edge's segment is traversable.
    i = np.floor(g.xy[:, 1] / 0.1).astype(int)
    j = np.floor(g.xy[:, 0] / 0.1).astype(int)
    assert km["traversable"][i, j].all()


def test_edges_are_collision_free_and_guideposts_follow_the_trail():
    km = _known_map(pose=(1.25, 1.05))
    g = build_viewpoint_graph(km, trail=np.array([[0.3, 0.3], [1.25, 1.05]]))
    assert g.xy[0] == pytest.approx([1.25, 1.05])
    # The right-hand nodes are within 1.5 m of the robot but behind the wall: no edge.
    assert np.hypot(*(g.xy[3] - g.xy[0])) < 1.5
    assert g.edges() == {(0, 1), (0, 2), (1, 2), (3, 4)}
    assert g.xy[1] == pytest.approx([0.55, 0.55]) and g.guidepost.tolist() == [1, 1, 0, 0, 0]
    assert g.neighbors[0, :3].tolist() == [0, 1, 2] and g.neighbor_mask[0].sum() == 3
    # max_nodes drops the farthest; k caps the neighbour slots.
    small = build_viewpoint_graph(km, GraphConfig(max_nodes=3, k=2))
    assert small.n == 3 and small.neighbors.shape == (3, 2)
    assert small.xy[1:] == pytest.approx(np.array([[0.55, 0.55], [0.55, 1.55]]))
    obs = graph_obs(small, 8)
    assert obs["nodes"].shape == (1, 8, 4) and int(obs["node_mask"].sum()) == 3


def test_graph_nodes_are_traversable_on_env_states(states):
    for _, info in states:
        km = info["known_map"]
        g = build_viewpoint_graph(km)
        assert 1 <= g.n <= 256
        res, (ox, oy) = km["resolution"], km["origin"]
        i = np.floor((g.xy[1:, 1] - oy) / res).astype(int)
        j = np.floor((g.xy[1:, 0] - ox) / res).astype(int)
        assert km["traversable"][i, j].all() and not km["unknown"][i, j].any()


def test_viewpoint_maps_to_the_nearest_reachable_frontier():
    d = np.full(F_MAX, np.inf)
    xy = np.zeros((F_MAX, 2))
    d[:4] = [3.0, 9.0, 2.0, np.inf]
    xy[:4] = [(5.0, 5.0), (11.0, 8.0), (11.0, 7.98), (13.0, 14.0)]
    info = {"frontier_distance_m": d, "frontier_xy": xy}
    assert viewpoint_to_frontier_row((13.0, 14.0), info) == 2  # 1 and 2 tie: smaller geodesic
    assert viewpoint_to_frontier_row((13.0, 14.0), info, tie_tol_m=0.0) == 1
    assert viewpoint_to_frontier_row((4.0, 3.0), info) == 0
    with pytest.raises(ValueError, match="no reachable frontier"):
        viewpoint_to_frontier_row(
            (0.0, 0.0), {**info, "frontier_distance_m": np.full(F_MAX, np.inf)}
        )


# ------------------------------------------------------------------------------------------
# Decisions, checkpoints, training


@pytest.mark.parametrize("deterministic", [True, False])
def test_every_decision_is_a_reachable_frontier_row(run, states, deterministic):
    policy = make_ariadne_policy(seed=1, checkpoint=run, deterministic=deterministic)
    assert POLICIES["ariadne"].endswith("ariadne:make_ariadne_policy")
    assert isinstance(make_policy("ariadne", checkpoint=run), AriadnePolicy)
    for obs, info in states:
        row, ms = policy.act(obs, info)
        assert 0 <= row < info["n_frontiers"] and np.isfinite(info["frontier_distance_m"][row])
        assert ms >= 0
        vp = np.asarray(policy.last_viewpoint)
        g = policy.last_graph
        assert any(np.array_equal(vp, g.xy[k]) for k in g.neighbors[0][g.neighbor_mask[0]])


def test_checkpoint_round_trip_gives_identical_decisions(states, tmp_path):
    torch.manual_seed(3)
    agent = AriadneAgent(TINY).eval()
    save_comparator(tmp_path / "a", agent, KIND)
    again, config = load_ariadne(tmp_path / "a")
    assert config["kind"] == KIND
    first, second = (
        make_ariadne_policy(checkpoint=tmp_path / "a"),
        make_ariadne_policy(checkpoint=tmp_path / "a"),
    )
    for obs, info in states:
        obs_t = graph_obs(build_viewpoint_graph(info["known_map"]), 256)
        assert torch.equal(agent.distribution(obs_t).probs, again.distribution(obs_t).probs)
        assert first.act(obs, info)[0] == second.act(obs, info)[0]
    with pytest.raises(ValueError, match="'kind'"):
        save_comparator(tmp_path / "b", agent, "ans-ppo")
        load_ariadne(tmp_path / "b")


def test_two_episode_training_run_writes_checkpoint_logs_and_card(run):
    with (run / "train_log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["update"]) for r in rows] == [1, 2]
    for column in ("mean_return", "mean_coverage", "policy_loss", "value_loss", "approx_kl"):
        assert all(np.isfinite(float(r[column])) for r in rows), column
    config = json.loads((run / "config.json").read_text())
    assert config["kind"] == KIND and config["train"]["episodes"] == 2
    assert config["agent"]["graph"]["k"] == 20
    assert config["command"] in (run / "README.md").read_text()


# ------------------------------------------------------------------------------------------
# Bad arguments


def test_bad_policy_arguments_raise(run, tmp_path):
    with pytest.raises(FileNotFoundError, match="train-comparator ariadne"):
        make_ariadne_policy(checkpoint=tmp_path / "missing")
    with pytest.raises(ValueError, match="deterministic"):
        make_ariadne_policy(checkpoint=run, deterministic="yes")
    with pytest.raises(ValueError, match="seed"):
        make_ariadne_policy(seed=-1, checkpoint=run)
    with pytest.raises(ValueError, match="checkpoint"):
        make_ariadne_policy(checkpoint=3)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(episodes=0), "episodes"),
        (dict(seed=-1), "seed"),
        (dict(workers=0), "workers"),
        (dict(sensor="sonar"), "sensor"),
        (dict(ppo="fast"), "ppo"),
        (dict(agent="big"), "agent"),
        (dict(out=None), "out"),
        (dict(progress="no"), "progress"),
    ],
)
def test_bad_training_arguments_raise_naming_the_argument(kwargs, name, tmp_path):
    args = dict(episodes=1, seed=0, out=tmp_path / "run")
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        train_ariadne(**args)
    assert not (tmp_path / "run" / "train_log.csv").exists()


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: GraphConfig(spacing_m=0.0), "spacing_m"),
        (lambda: GraphConfig(edge_m=-1.0), "edge_m"),
        (lambda: GraphConfig(k=1), "k"),
        (lambda: GraphConfig(max_nodes=1), "max_nodes"),
        (lambda: GraphConfig(sensor_range_m=float("nan")), "sensor_range_m"),
        (lambda: AriadneAgentConfig(hidden=30, heads=4), "heads"),
        (lambda: AriadneAgentConfig(layers=0), "layers"),
        (lambda: AriadneAgentConfig(graph={}), "graph"),
        (lambda: AriadneAgent("small"), "config"),
    ],
)
def test_bad_configs_raise_naming_the_argument(make, name):
    with pytest.raises(ValueError, match=name):
        make()
