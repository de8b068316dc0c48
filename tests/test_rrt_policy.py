"""RRT-Info, the UPEN-style global policy: an RRT in the known map scored by information gain."""

from __future__ import annotations

import numpy as np
import pytest

from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy, rrt
from cso_tutorial.exploration.policies import POLICIES
from cso_tutorial.exploration.rrt import RRTInfoPolicy, path_gains
from cso_tutorial.mapping.disc import disc_mask
from cso_tutorial.world import generate_floorplan

#: Small seeded scenes; the depth regime (a narrow 3 m fan) leaves several decisions per episode.
SCENES = (("small", 1), ("small", 2), ("small", 300))


def _env(category: str, seed: int) -> ExplorationEnv:
    plan = generate_floorplan(category, seed)
    return ExplorationEnv(plan=plan, config=make_config(map_channels=False, sensor="depth"))


@pytest.fixture(scope="module")
def state():
    """One decision state (obs, info) of a small scene, a few decisions into the episode."""
    env = _env("small", 1)
    obs, info = env.reset(seed=0)
    greedy = make_policy("greedy-info")
    for _ in range(2):
        obs, _, term, trunc, info = env.step(greedy.select(obs, info))
        assert not (term or trunc)
    return obs, info


def test_registered_lazily_and_documented():
    assert POLICIES["rrt-info"] == "cso_tutorial.exploration.rrt:make_rrt_policy"
    policy = make_policy("rrt-info", seed=4)
    assert isinstance(policy, RRTInfoPolicy) and policy.name == "rrt-info"
    assert policy.seed == 4 and not policy.needs_map
    doc = rrt.__doc__ + RRTInfoPolicy.__doc__
    assert "Uncertainty-driven Planner for Exploration and Navigation" in doc
    assert "Georgakis et al., ICRA 2022" in RRTInfoPolicy.__doc__
    assert "information gain" in RRTInfoPolicy.__doc__ and "ensemble" in RRTInfoPolicy.__doc__


def test_same_seed_same_decision(state):
    obs, info = state
    a, b = RRTInfoPolicy(seed=7), RRTInfoPolicy(seed=7)
    row_a, row_b = a.select(obs, info), b.select(obs, info)
    assert row_a == row_b
    np.testing.assert_array_equal(a.last_tree.xy, b.last_tree.xy)
    np.testing.assert_array_equal(a.last_tree.score, b.last_tree.score)
    # reset restarts the generator: the same tree again.
    first = a.last_tree.xy.copy()
    a.select(obs, info)
    a.reset()
    assert a.select(obs, info) == row_a
    np.testing.assert_array_equal(a.last_tree.xy, first)
    # Another seed grows another tree.
    c = RRTInfoPolicy(seed=8)
    c.select(obs, info)
    assert c.last_tree.xy.shape != first.shape or not np.array_equal(c.last_tree.xy, first)


@pytest.mark.parametrize(("category", "seed"), SCENES)
def test_decisions_are_valid_rows_and_nodes_are_known_free(category, seed):
    env = _env(category, seed)
    obs, info = env.reset(seed=0)
    policy = make_policy("rrt-info", seed=seed)
    res = env.plan.resolution
    for _ in range(4):
        row, _ms = policy.act(obs, info)
        assert obs["action_mask"][row] == 1
        tree = policy.last_tree
        assert tree is not None and tree.n > 1
        i = np.floor((tree.xy[:, 1] - env.plan.origin[1]) / res).astype(int)
        j = np.floor((tree.xy[:, 0] - env.plan.origin[0]) / res).astype(int)
        assert env.grid.free[i, j].all()  # never unknown, never occupied
        assert not env.grid.unknown[i, j].any() and not env.grid.occupied[i, j].any()
        assert env.decision.traversable[i, j].all()  # and clear of the inflated obstacles
        # Edges are at most step_m long; path lengths add up along the tree.
        k = np.arange(1, tree.n)
        edge = np.hypot(*(tree.xy[k] - tree.xy[tree.parent[k]]).T)
        assert (edge <= policy.step_m + 1e-9).all()
        np.testing.assert_allclose(tree.length_m[k], tree.length_m[tree.parent[k]] + edge)
        np.testing.assert_allclose(tree.score, tree.gain_m2 - policy.length_cost * tree.length_m)
        assert tree.score[tree.best] == tree.score.max()
        obs, _, term, trunc, info = env.step(row)
        if term or trunc:
            break


def test_path_gains_count_each_unknown_cell_once():
    rng = np.random.default_rng(0)
    unknown = rng.random((40, 50)) < 0.4
    ij = rng.integers([0, 0], [40, 50], size=(25, 2))
    parent = np.array([-1] + [int(rng.integers(k)) for k in range(1, 25)])
    radius = 3.5
    got = path_gains(ij, parent, unknown, radius)
    r = disc_mask(radius).shape[0] // 2
    ii, jj = np.mgrid[0:40, 0:50]
    for k in range(25):
        covered = np.zeros_like(unknown)
        node = k
        while node >= 0:  # the disc of every node on the path, by brute force
            covered |= (ii - ij[node, 0]) ** 2 + (jj - ij[node, 1]) ** 2 <= (radius + 1e-9) ** 2
            node = parent[node]
        assert got[k] == np.count_nonzero(covered & unknown), k
    assert r == 3


def test_path_end_maps_to_nearest_valid_frontier(state):
    obs, info = state
    policy = RRTInfoPolicy(seed=1)
    row = policy.select(obs, info)
    end = np.asarray(policy.last_target_xy)
    valid = np.flatnonzero(obs["action_mask"])
    dist = np.hypot(*(info["frontier_xy"][valid] - end).T)
    assert dist[valid == row][0] <= dist.min() + policy.tie_tol_m
    np.testing.assert_array_equal(policy.last_tree.path()[-1], end)
    np.testing.assert_array_equal(policy.last_tree.path()[0], policy.last_tree.xy[0])


def test_no_traversable_cell_falls_back_to_nearest_valid_frontier(state):
    obs, info = state
    km = dict(info["known_map"], traversable=np.zeros_like(info["known_map"]["traversable"]))
    policy = RRTInfoPolicy(seed=0)
    row = policy.select(obs, dict(info, known_map=km))
    valid = np.flatnonzero(obs["action_mask"])
    assert row == valid[np.argmin(info["frontier_distance_m"][valid])]
    assert policy.last_tree is None


def test_needs_the_known_map(state):
    obs, info = state
    bare = {k: v for k, v in info.items() if k != "known_map"}
    with pytest.raises(ValueError, match="known_map"):
        RRTInfoPolicy(seed=0).select(obs, bare)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_samples": 0}, r"n_samples must be an integer in \[1, 100000\]"),
        ({"n_samples": 2.5}, r"n_samples must be an integer in \[1, 100000\]"),
        ({"n_samples": True}, r"n_samples must be an integer in \[1, 100000\]"),
        ({"n_samples": 10**6}, r"n_samples must be an integer in \[1, 100000\]"),
        ({"step_m": 0.0}, r"step_m must be a finite number > 0"),
        ({"step_m": float("inf")}, r"step_m must be a finite number > 0"),
        ({"length_cost": -1.0}, r"length_cost must be a finite number >= 0"),
        ({"length_cost": float("nan")}, r"length_cost must be a finite number >= 0"),
        ({"sensor_range_m": 0}, r"sensor_range_m must be a finite number > 0 or None"),
        ({"sensor_range_m": "2"}, r"sensor_range_m must be a finite number > 0 or None"),
        ({"tie_tol_m": -0.1}, r"tie_tol_m must be a finite number >= 0"),
        ({"seed": -1}, r"seed must be None or an integer >= 0"),
        ({"seed": 1.5}, r"seed must be None or an integer >= 0"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RRTInfoPolicy(**kwargs)
    with pytest.raises(ValueError, match=message):
        make_policy("rrt-info", **kwargs)
