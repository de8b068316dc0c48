"""Greedy planning time per global decision over whole episodes on large maps, by stage.

A decision's planning time is the env's state part (traversable map, frontiers, FMM from the
robot, frontier distances, frontier entropy, valid-range mask) plus the policy's selection. The
critic's map channels are off: no policy needs them at inference. The CSO paper's Table 1:
Greedy 0.015 s per decision. Also prints the local-step cost (scan, map update, local policy,
physics) and the FMM cost with and without coarsening on the final map.

    python benchmarks/bench_planning.py [--maps data/maps/large-1.yaml ...] [--seed 0]
        [--sensors lidar depth] [--policies greedy-dist greedy-info]

``--sensors`` picks the regimes (default both: lidar, the CSO paper's real robot; depth, its
simulated experiments: more, smaller decisions on the same map), ``--policies`` the greedy
policies (default both).

Wall times on a shared machine vary with its load; the script prints the load average and, per
decision, the CPU time of the deciding thread as well.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cso_tutorial.exploration import (  # noqa: E402
    REGIMES,
    ExplorationEnv,
    make_config,
    make_policy,
)
from cso_tutorial.exploration.drive import Explorer  # noqa: E402
from cso_tutorial.planning.fmm import geodesic_field, world_to_fractional_ij  # noqa: E402
from cso_tutorial.settings import data_dir  # noqa: E402
from cso_tutorial.world import load_map  # noqa: E402

TARGET_MS = 15.0
STAGES = ("traversable", "frontiers", "fmm", "distances", "entropy", "mask", "select")


class CpuTimedExplorer(Explorer):
    """Also records the CPU time of each decision's state (``thread_time``): on a loaded
    machine wall time includes waiting for a core, CPU time does not."""

    def decide(self):
        t0 = time.thread_time()
        decision = super().decide()
        self.state_cpu_ms = (time.thread_time() - t0) * 1e3
        return decision


class CpuTimedEnv(ExplorationEnv):
    """The env, its decisions CPU-timed (``env.explorer.state_cpu_ms``)."""

    explorer_type = CpuTimedExplorer


def episode(env: CpuTimedEnv, seed: int, name: str = "greedy-dist"):
    """Policy ``name`` to the end: per-decision stage wall times (ms), per-decision CPU ms,
    wall s, local steps, coverage."""
    policy = make_policy(name, seed=seed)
    obs, info = env.reset(seed=seed)
    rows: list[dict[str, float]] = []
    cpu: list[float] = []
    t0 = time.perf_counter()
    done = False
    while not done:
        row = dict(env.decision.timings_ms)
        c0 = time.thread_time()
        action, row["select"] = policy.act(obs, info)
        cpu.append(env.explorer.state_cpu_ms + (time.thread_time() - c0) * 1e3)
        rows.append(row)
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
    wall = time.perf_counter() - t0
    times = {s: np.array([r.get(s, 0.0) for r in rows]) for s in STAGES}
    return times, np.array(cpu), wall, info["steps"], info["coverage"]


def fmm_cost(env: ExplorationEnv, max_cells, repeats: int = 20) -> float:
    """Mean ms of one FMM from the robot on the env's current traversable map."""
    x, y, _ = env.world.pose
    src = world_to_fractional_ij(x, y, env.plan.origin, env.plan.resolution)
    trav = env.decision.traversable
    t0 = time.perf_counter()
    for _ in range(repeats):
        geodesic_field(trav, src, env.plan.resolution, max_cells=max_cells)
    return (time.perf_counter() - t0) / repeats * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--maps",
        nargs="+",
        default=[
            str(data_dir() / "maps" / "large-1.yaml"),
            str(data_dir() / "maps" / "slam-like-office.yaml"),
        ],
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--sensors", nargs="+", choices=tuple(REGIMES), default=list(REGIMES), help="regimes"
    )
    parser.add_argument("--policies", nargs="+", default=["greedy-dist", "greedy-info"])
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; one thread")
    worst = {}
    for sensor in args.sensors:
        for name in args.policies:
            for path in args.maps:
                worst_key = (sensor, name)
                means = run_one(path, sensor, name, args.seed)
                old = worst.get(worst_key, (0.0, 0.0))
                worst[worst_key] = (max(old[0], means[0]), max(old[1], means[1]))
    print("\nmean planning time per decision, worst map:")
    for (sensor, name), (wall, cpu) in worst.items():
        verdict = "PASS" if wall <= TARGET_MS else "FAIL"
        print(
            f"  {sensor:>5} {name:>12}: wall {wall:6.2f} ms, CPU {cpu:6.2f} ms; target <= "
            f"{TARGET_MS:.0f} ms (the CSO paper's Table 1): {verdict} (wall)"
        )


def run_one(path: str, sensor: str, name: str, seed: int) -> tuple[float, float]:
    """One episode of ``name`` on the map at ``path`` in regime ``sensor``, its stage table
    printed; returns the mean wall and CPU ms per decision."""
    plan = load_map(path)
    env = CpuTimedEnv(plan=plan, config=make_config(map_channels=False, sensor=sensor))
    times, cpu, wall, steps, cov = episode(env, seed, name)
    total = sum(times.values())
    print(
        f"\n{sensor} regime, {name}, {path}: {plan.shape[1]} x {plan.shape[0]} cells, "
        f"{plan.traversable_area_m2:.0f} m^2 ({plan.size_category}); "
        f"{total.size} decisions, {steps} local steps, coverage {cov:.3f}, wall {wall:.1f} s"
    )
    print(f"{'stage':>12} {'mean ms':>8} {'p95 ms':>8}")
    for s in STAGES:
        print(f"{s:>12} {times[s].mean():>8.2f} {np.percentile(times[s], 95):>8.2f}")
    print(f"{'decision':>12} {total.mean():>8.2f} {np.percentile(total, 95):>8.2f}")
    print(f"{'(CPU time)':>12} {cpu.mean():>8.2f} {np.percentile(cpu, 95):>8.2f}")
    state_s = (total.sum() - times["select"].sum()) / 1e3
    print(
        f"local steps: {(wall - state_s) / max(steps, 1) * 1e3:.2f} ms each "
        f"(scan, map update, traversable map, local policy, physics, replanning)"
    )
    full, coarse = fmm_cost(env, None), fmm_cost(env, env.config.max_cells)
    print(
        f"FMM on the final map: {full:.2f} ms full resolution, {coarse:.2f} ms coarsened "
        f"(max_cells {env.config.max_cells}): {full / coarse:.1f}x"
    )
    return float(total.mean()), float(cpu.mean())


if __name__ == "__main__":
    main()
