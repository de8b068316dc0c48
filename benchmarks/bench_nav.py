"""Benchmark: steps per second of the short-range navigation envs with random actions.

Prints, for ``cso_tutorial/ShortRangeNav-v0`` and ``cso_tutorial/ShortRangeNavSimple-v0`` made with
``gymnasium.make`` (so with gymnasium's default wrappers), the steps per second of random actions
(resets included, the lazily built layout pool warmed up first), the mean cost of a reset, and the
ratio against gymnasium's ``Pendulum-v1`` stepped the same way in the same process; then the
complex env with the map guide (``guide="map"``: lidar marking, Fast Marching replans, the
waypoint) and its ratio against the same env without it. Single-threaded (numpy on one core).

    python benchmarks/bench_nav.py [--steps N]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402

import cso_tutorial.navigation as nav  # noqa: E402


def steps_per_second(env: gym.Env, steps: int, seed: int = 0) -> tuple[float, int]:
    """Random-action steps per second (resets included) and the number of episodes ended."""
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)
    episodes = 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
            episodes += 1
    return steps / (time.perf_counter() - t0), episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    args = parser.parse_args()
    pendulum = gym.make("Pendulum-v1")
    ref, _ = steps_per_second(pendulum, args.steps)
    print(f"Pendulum-v1:              {ref:9.0f} steps/s")
    variants = [(env_id, {}) for env_id in nav.ENV_IDS.values()]
    variants.append((nav.ENV_IDS["complex"], {"guide": "map"}))
    plain = {}
    for env_id, kwargs in variants:
        env = gym.make(env_id, **kwargs)
        t0 = time.perf_counter()
        n = getattr(env.unwrapped, "n_layouts", 1)
        for s in range(8 * n):  # builds every layout of the pool once
            env.reset(seed=s)
        warm = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(1000):
            env.reset()
        reset_us = (time.perf_counter() - t0) * 1e3
        sps, episodes = steps_per_second(env, args.steps)
        name = env_id + "".join(f" {k}={v}" for k, v in kwargs.items())
        extra = f"  ratio vs without {sps / plain[env_id]:.3f}" if kwargs else ""
        plain.setdefault(env_id, sps)
        print(
            f"{name:33s} {sps:9.0f} steps/s  ratio vs Pendulum-v1 {sps / ref:.3f}  "
            f"reset {reset_us:.0f} us  ({episodes} episodes in {args.steps} steps, pool of "
            f"{n} layouts warmed in {warm:.2f} s){extra}"
        )
        env.close()


if __name__ == "__main__":
    main()
