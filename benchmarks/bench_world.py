"""Benchmark: one 61-beam scan plus one physics step per iteration on a middle generated map.

Prints steps per second of ``World.step`` + ``World.scan`` (the vectorised slab lidar) and of the
same loop with a naive per-beam ``Space.segment_query_first`` lidar, measured in the same process,
and their ratio. Single-threaded (numpy on one core).

    python benchmarks/bench_world.py [--steps N]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pymunk  # noqa: E402

from cso_tutorial.world import PIONEER_3AT, PIONEER_LIDAR, World, generate_floorplan  # noqa: E402


def naive_scan(world: World) -> np.ndarray:
    """The per-beam pymunk query loop the vectorised lidar replaces."""
    x, y, th = world.pose
    spec, off = PIONEER_LIDAR, world.robot.lidar_offset
    lx, ly = x + off * np.cos(th), y + off * np.sin(th)
    walls = pymunk.ShapeFilter(mask=0b01)
    out = np.empty(spec.n_beams)
    for k, a in enumerate(th + world.lidar.angles):
        end = (lx + spec.range_max * np.cos(a), ly + spec.range_max * np.sin(a))
        hit = world.space.segment_query_first((lx, ly), end, 0.0, walls)
        out[k] = spec.range_max if hit is None else max(hit.alpha * spec.range_max, spec.range_min)
    return out


def run(scan_fn, steps: int, seed: int) -> float:
    plan = generate_floorplan("middle", 1)
    world = World(plan, PIONEER_3AT, PIONEER_LIDAR, dt=0.1)
    rng = np.random.default_rng(seed)
    cmds = np.stack([rng.uniform(0, 1, steps), rng.uniform(-1, 1, steps)], axis=1)
    t0 = time.perf_counter()
    for v, w in cmds:
        world.step(v, w)
        scan_fn(world)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    args = parser.parse_args()
    plan = generate_floorplan("middle", 1)
    world = World(plan, PIONEER_3AT, PIONEER_LIDAR, dt=0.1)
    for _ in range(50):  # the two lidars agree (to float rounding) before we time them
        world.step(0.8, 0.3)
        assert np.allclose(world.scan().ranges, naive_scan(world), atol=1e-6)
    fast = run(lambda w: w.scan(), args.steps, 0)
    naive = run(naive_scan, args.steps // 4, 0)
    print(f"map middle-1, {len(plan.boxes)} wall boxes, {world.substeps} physics substeps/step")
    print(f"vectorised lidar + step : {fast:9.0f} steps/s")
    print(f"naive query loop + step : {naive:9.0f} steps/s")
    print(f"ratio                   : {fast / naive:9.2f}x")


if __name__ == "__main__":
    main()
