"""GroupedSubprocVecEnv: the same transitions as DummyVecEnv, envs reachable in the workers."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from cso_tutorial.navigation.study import RunSpec, make_env, make_vec_env
from cso_tutorial.navigation.vec import GroupedSubprocVecEnv, split_evenly


def test_split_evenly_covers_every_index_once_in_order():
    assert split_evenly(5, 2) == [range(0, 3), range(3, 5)]
    assert split_evenly(4, 4) == [range(k, k + 1) for k in range(4)]
    assert [i for r in split_evenly(16, 3) for i in r] == list(range(16))
    with pytest.raises(ValueError, match="parts"):
        split_evenly(2, 3)


def _rollout(venv, steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    obs = [venv.reset()]
    out = []
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (venv.num_envs, 2)).astype(np.float32)
        o, r, d, infos = venv.step(actions)
        obs.append(o)
        term = [i.get("terminal_observation") for i in infos]
        out.append((r, d, [i["TimeLimit.truncated"] for i in infos], term))
    return np.stack(obs), out


def test_grouped_workers_give_the_dummy_vec_envs_transitions():
    spec = RunSpec(env="simple", config="ppo_default", n_envs=3)
    dummy = make_vec_env(spec)
    grouped = make_vec_env(RunSpec(**{**vars(spec), "env_workers": 2}))
    try:
        assert isinstance(grouped.unwrapped, GroupedSubprocVecEnv)
        obs_d, steps_d = _rollout(dummy, 120)
        obs_g, steps_g = _rollout(grouped, 120)
        np.testing.assert_array_equal(obs_d, obs_g)
        dones = 0
        for (r1, d1, t1, o1), (r2, d2, t2, o2) in zip(steps_d, steps_g, strict=True):
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(d1, d2)
            assert t1 == t2
            for a, b in zip(o1, o2, strict=True):
                assert (a is None) == (b is None)
                if a is not None:
                    np.testing.assert_array_equal(a, b)
            dones += int(d1.sum())
        assert dones > 0  # the auto-reset path was exercised
    finally:
        dummy.close()
        grouped.close()


def test_env_method_and_attributes_reach_the_envs_in_the_workers():
    fns = [partial(make_env, RunSpec(env="complex", config="ppo_default")) for _ in range(3)]
    venv = GroupedSubprocVecEnv(fns, n_workers=2)
    try:
        venv.env_method("set_goal_distance", (1.0, 3.0), indices=[0, 2])
        assert venv.get_attr("goal_distance") == [(1.0, 3.0), (1.0, 10.0), (1.0, 3.0)]
        venv.env_method("set_total_steps", 7)
        assert venv.get_attr("total_steps") == [7, 7, 7]
        assert venv.env_is_wrapped(type(fns[0]().unwrapped)) == [False] * 3
    finally:
        venv.close()
    assert venv.closed


@pytest.mark.parametrize("bad", [0, 4, 1.5, True])
def test_bad_worker_counts_are_refused(bad):
    fns = [partial(make_env, RunSpec(env="simple", config="ppo_default"))] * 3
    with pytest.raises(ValueError, match="n_workers"):
        GroupedSubprocVecEnv(fns, n_workers=bad)
    with pytest.raises(ValueError, match="env_workers"):
        RunSpec(env="simple", config="ppo_default", n_envs=3, env_workers=bad)


def test_the_batched_vec_env_gives_the_dummy_vec_envs_transitions_until_a_contact():
    """Batched physics and lidar equal pymunk's and the env's own, step for step, except on the
    step after an episode that ended in contact (pymunk's stale contact from it, which the
    batched path models only roughly): each env is compared up to that step."""
    import dataclasses

    from cso_tutorial.navigation.vec import BatchedNavVecEnv

    spec = RunSpec(env="complex", config="ppo_default", n_envs=6, layouts="procedural")
    spec = dataclasses.replace(spec, episodes_per_layout=3, shaping_weight=0.1, lidar="log")
    dummy = make_vec_env(spec)
    fast = make_vec_env(dataclasses.replace(spec, batched_env=True))
    assert isinstance(fast, BatchedNavVecEnv) and "batchenv" in fast_name(spec)
    rng = np.random.default_rng(1)
    a, b = dummy.reset(), fast.reset()
    np.testing.assert_array_equal(a, b)
    live = np.ones(6, dtype=bool)
    compared = ends = 0
    for _ in range(300):
        actions = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
        actions[:, 0] = np.abs(actions[:, 0])  # forward, turning a little: long episodes that
        actions[:, 1] *= 0.3  # end in walls, beam collisions and timeouts
        a, ra, da, ia = dummy.step(actions)
        b, rb, db, ib = fast.step(actions)
        for i in np.flatnonzero(live):
            np.testing.assert_allclose(a[i], b[i], rtol=0, atol=1e-6)
            assert ra[i] == pytest.approx(rb[i], abs=1e-6) and da[i] == db[i]
            assert ia[i]["outcome"] == ib[i]["outcome"]
            compared += 1
            if da[i]:
                ends += 1
                live[i] = not ia[i]["contact"]
    assert compared > 300 and ends >= 3
    with pytest.raises(ValueError, match="batches ShortRangeNavEnv only"):
        BatchedNavVecEnv([partial(make_env, RunSpec(env="simple", config="ppo_default"))])


def fast_name(spec: RunSpec) -> str:
    import dataclasses

    return dataclasses.replace(spec, batched_env=True).name
