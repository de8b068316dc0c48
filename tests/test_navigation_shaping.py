"""Potential-based shaping: the terms telescope, weight 0 is the sparse reward, annealing ends.

``shaping_weight = w`` adds ``w_t * (gamma * Phi(s') - Phi(s))`` to the sparse reward, ``Phi``
minus the geodesic distance to the goal, ``Phi(s') = 0`` on a terminating step. Each test runs a
shaped env beside a sparse one on the same seed and actions (shaping never changes the motion),
so the difference of their rewards is the shaping paid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import cso_tutorial.navigation as nav
from cso_tutorial.navigation.envs import hospital_layout
from cso_tutorial.navigation.hospital import PASS_CLEARANCE
from cso_tutorial.planning import geodesic_field, world_to_fractional_ij

STOP = np.array([-1.0, 0.0], dtype=np.float32)


def lockstep(shaped, sparse, seed: int, policy=None, steps: int = 10_000):
    """Reset both envs with ``seed`` and drive them with the same actions (``policy`` on the
    sparse env's observations, or standing still) until the episode ends; the per-step
    ``(reward, sparse reward, info)`` and the reset info of the shaped env."""
    _, info0 = shaped.reset(seed=seed)
    obs, _ = sparse.reset(seed=seed)
    if policy is not None:
        policy.reset()
    rows = []
    for _ in range(steps):
        action = STOP if policy is None else policy.predict(obs)[0]
        obs_s, r, term, trunc, info = shaped.step(action)
        obs, r0, term0, trunc0, _ = sparse.step(action)
        np.testing.assert_array_equal(obs_s, obs)
        assert (term, trunc) == (term0, trunc0)
        rows.append((r, r0, info))
        if term or trunc:
            break
    return rows, info0


def test_weight_zero_is_the_sparse_reward_bit_for_bit():
    for make in (nav.ShortRangeNavEnv, nav.ShortRangeNavSimpleEnv):
        off = make(shaping_weight=0.0, shaping_gamma=0.5, shaping_anneal_steps=7)
        rows, info0 = lockstep(off, make(), seed=2, policy=nav.GapFollower())
        assert len(rows) > 5
        for r, r0, info in rows:
            assert r == r0 and r in (-1.0, 0.0, 1.0)
            assert "shaping" not in info and "potential" not in info
        assert "potential" not in info0 and off.shaping_weight == 0.0


@pytest.mark.parametrize("ends", ["terminated", "truncated"])
def test_with_gamma_one_the_terms_sum_to_the_potential_difference(ends):
    steps = 300 if ends == "terminated" else 40
    shaped = nav.ShortRangeNavEnv(shaping_weight=0.7, shaping_gamma=1.0, max_episode_steps=steps)
    sparse = nav.ShortRangeNavEnv(max_episode_steps=steps)
    for seed in range(10):
        rows, info0 = lockstep(shaped, sparse, seed, policy=nav.GapFollower())
        last = rows[-1][2]
        if (ends == "terminated") == last["outcome"].terminated:
            break
    assert (ends == "terminated") == last["outcome"].terminated and len(rows) >= 10
    phi_0 = info0["potential"]
    phi_end = 0.0 if last["outcome"].terminated else last["potential"]  # absorbing: Phi = 0
    terms = [info["shaping"] for _, _, info in rows]
    assert math.fsum(terms) == pytest.approx(phi_end - phi_0, abs=1e-9)
    for r, r0, info in rows:
        assert info["shaping_weight"] == 0.7
        assert r - r0 == pytest.approx(0.7 * info["shaping"], abs=1e-12)
    paid = math.fsum(r - r0 for r, r0, _ in rows)
    assert paid == pytest.approx(0.7 * (phi_end - phi_0), abs=1e-9)
    # Phi(s_0) is minus the env's geodesic start-goal distance (read between block centres)
    assert -phi_0 == pytest.approx(info0["geodesic_distance"], abs=0.25)
    assert info0["shaping"] == 0.0


def test_with_gamma_below_one_the_discounted_terms_telescope():
    gamma = 0.9
    shaped = nav.ShortRangeNavSimpleEnv(shaping_weight=1.0, shaping_gamma=gamma)
    rows, info0 = lockstep(shaped, nav.ShortRangeNavSimpleEnv(), 4, policy=nav.GapFollower())
    last = rows[-1][2]
    assert last["success"]
    total = math.fsum(gamma**t * info["shaping"] for t, (_, _, info) in enumerate(rows))
    assert total == pytest.approx(-info0["potential"], abs=1e-9)  # gamma^T * 0 - Phi(s_0)
    assert -info0["potential"] == pytest.approx(info0["start_distance"], abs=1e-12)  # empty room


def test_the_potential_is_minus_the_geodesic_distance_and_finite_where_the_robot_can_be():
    env = nav.ShortRangeNavEnv(shaping_weight=1.0)
    env.reset(seed=3)
    plan, masks = hospital_layout(env.hospital_seed)
    phi = env._potential
    gx, gy = env.goal
    assert -0.25 <= phi(gx, gy) <= 0.0
    # reference: the planning package's Fast Marching on the 5 cm path cells, from the goal
    trav = masks.clearance >= PASS_CLEARANCE
    ref = geodesic_field(trav, world_to_fractional_ij(gx, gy, plan.origin, 0.05), 0.05).full()
    rng = np.random.default_rng(0)
    free = np.argwhere(masks.clearance >= 0.2)  # tighter than any path cell: still finite
    for i, j in free[rng.integers(len(free), size=300)]:
        assert math.isfinite(phi(*(float(v) for v in plan.cell_to_world(i, j))))
    compared = 0
    for i, j in masks.start_cells[rng.integers(len(masks.start_cells), size=300)]:
        x, y = (float(v) for v in plan.cell_to_world(i, j))
        d = -phi(x, y)
        assert d >= math.hypot(x - gx, y - gy) - 0.2  # never much shorter than the straight line
        if math.isfinite(ref[i, j]):
            compared += 1
            assert d == pytest.approx(ref[i, j], abs=0.35 + 0.05 * ref[i, j])
    assert compared > 50


def test_annealing_reaches_zero_at_the_stated_step():
    s = nav.PotentialShaping(weight=2.0, gamma=0.99, anneal_steps=50)
    assert s.weight_at(0) == 2.0 and s.weight_at(25) == 1.0
    assert s.weight_at(49) == pytest.approx(2.0 / 50) and s.weight_at(49) > 0
    assert s.weight_at(50) == 0.0 and s.weight_at(10_000) == 0.0
    assert nav.PotentialShaping(weight=2.0).weight_at(10**9) == 2.0  # no annealing: constant
    # in an env: the t-th step (counted across episodes) pays 2 * (1 - t / 30), 0 from t = 30 on
    shaped = nav.ShortRangeNavSimpleEnv(shaping_weight=2.0, shaping_anneal_steps=30)
    sparse = nav.ShortRangeNavSimpleEnv()
    shaped.max_episode_steps = sparse.max_episode_steps = 15  # so the count crosses episodes
    weights, rewards = [], []
    for seed in (0, 1, 2):
        rows, _ = lockstep(shaped, sparse, seed, policy=nav.GapFollower())
        weights += [info["shaping_weight"] for _, _, info in rows]
        rewards += [(r, r0) for r, r0, _ in rows]
    assert len(weights) == shaped.total_steps == 45
    np.testing.assert_allclose(weights[:30], [2.0 * (1 - t / 30) for t in range(30)], atol=1e-12)
    assert weights[29] > 0 and weights[30:] == [0.0] * 15
    assert all(r == r0 for r, r0 in rewards[30:])  # the sparse reward exactly, from step 30 on
    assert any(r != r0 for r, r0 in rewards[:30])
    assert shaped.shaping_weight == 0.0
    _, info = shaped.reset(seed=5)  # annealed away: no field is built any more
    assert shaped._potential is None and math.isnan(info["potential"])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"shaping_weight": -1.0}, "shaping_weight"),
        ({"shaping_weight": float("nan")}, "shaping_weight"),
        ({"shaping_weight": 1.0, "shaping_gamma": 0.0}, "shaping_gamma"),
        ({"shaping_weight": 1.0, "shaping_gamma": 1.5}, "shaping_gamma"),
        ({"shaping_weight": 1.0, "shaping_anneal_steps": 0}, "shaping_anneal_steps"),
        ({"shaping_weight": 1.0, "reward_mode": "shaped"}, "reward_mode"),
    ],
)
def test_bad_shaping_arguments_raise(kwargs, match):
    for make in (nav.ShortRangeNavEnv, nav.ShortRangeNavSimpleEnv):
        with pytest.raises(ValueError, match=match):
            make(**kwargs)
