"""CSO, Greedy-Dist, Greedy-Info and Random on the 29 test scenes (a quick script; the
``evaluate`` command is the full evaluation).

Every policy explores every test scene of :mod:`cso_tutorial.exploration.scenes` from the plan's
start with the env's default step budget by size category (small 500, middle 1000, large 2000,
super-large 3000 local steps), env seed 0, policy seed 0. Prints mean final coverage and steps
to 90 % coverage per policy and size category (steps to 90 % averaged over the episodes that got
there, with their count), and optionally writes one CSV row per episode.

    python benchmarks/eval_cso_test_scenes.py [--policies cso greedy-dist ...] [--csv PATH]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import torch

from cso_tutorial.exploration import POLICIES as REGISTRY
from cso_tutorial.exploration import (
    ExplorationEnv,
    make_config,
    make_policy,
    register_policy,
    run_episode,
)
from cso_tutorial.exploration.scenes import SPLIT_COUNTS, scenes

POLICIES = ("cso", "greedy-dist", "greedy-info", "random")


def _checkpoint_factory(name: str, folder: str):
    from cso_tutorial.cso.policy import CsoPolicy

    def make(seed=None, **kwargs):
        policy = CsoPolicy(folder, seed=seed, **kwargs)
        policy.name = name
        return policy

    return make


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES))
    parser.add_argument("--split", default="test", choices=sorted(SPLIT_COUNTS))
    parser.add_argument("--csv", help="write one row per episode here")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--checkpoint",
        action="append",
        default=[],
        metavar="NAME=DIR",
        help="also evaluate the CSO checkpoint in DIR under policy name NAME",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    if "cso" not in REGISTRY:
        register_policy("cso", "cso_tutorial.cso.policy:make_cso_policy")
    for spec in args.checkpoint:
        name, _, folder = spec.partition("=")
        if not name or not folder:
            raise SystemExit(f"--checkpoint wants NAME=DIR, got {spec!r}")
        register_policy(name, _checkpoint_factory(name, folder))
        args.policies.append(name)
    for name in args.policies:
        make_policy(name, seed=args.seed)  # fail before any work on an unknown name

    rows = []
    t0 = time.perf_counter()
    for scene in scenes(args.split):
        env = ExplorationEnv(
            plan=scene.floorplan(), config=make_config(sensor="lidar", map_channels=False)
        )
        for name in args.policies:
            result = run_episode(env, make_policy(name, seed=args.seed), seed=args.seed)
            s = result.summary()
            rows.append(
                {
                    "policy": name,
                    "scene": scene.name,
                    "category": scene.category,
                    "final_coverage": s["final_coverage"],
                    "steps_to_90": s["steps_to_90"],
                    "path_to_90_m": s["path_to_90_m"],
                    "steps": s["steps"],
                    "mean_planning_ms": s["mean_planning_ms"],
                    "p95_planning_ms": s["p95_planning_ms"],
                }
            )
            print(
                f"{time.perf_counter() - t0:7.0f} s {scene.name:>18} {name:>12}: coverage "
                f"{s['final_coverage']:.3f}, steps to 90 % {s['steps_to_90']}",
                flush=True,
            )
    if args.csv:
        Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)

    print(
        f"\n{args.split} split, {len(rows) // len(args.policies)} scenes, "
        f"{time.perf_counter() - t0:.0f} s"
    )
    cats = list(SPLIT_COUNTS[args.split]) + ["all"]
    print(f"{'policy':>12} " + " ".join(f"{c:>22}" for c in cats))
    for name in args.policies:
        cells = []
        for c in cats:
            sel = [r for r in rows if r["policy"] == name and (c == "all" or r["category"] == c)]
            cov = np.mean([r["final_coverage"] for r in sel])
            hit = [r["steps_to_90"] for r in sel if r["steps_to_90"] is not None]
            s90 = f"{np.mean(hit):.0f} ({len(hit)}/{len(sel)})" if hit else f"- (0/{len(sel)})"
            cells.append(f"{cov:.3f} | {s90:>11}")
        print(f"{name:>12} " + " ".join(f"{c:>22}" for c in cells))
    print("cells: mean final coverage | mean steps to 90 % (episodes reaching 90 %)")
    # Steps to 90 % on the scenes every policy reached, so the means compare like with like.
    common = [
        sc
        for sc in {r["scene"] for r in rows}
        if all(r["steps_to_90"] is not None for r in rows if r["scene"] == sc)
    ]
    for name in args.policies:
        vals = [r["steps_to_90"] for r in rows if r["policy"] == name and r["scene"] in common]
        plan_ms = [r["mean_planning_ms"] for r in rows if r["policy"] == name]
        print(
            f"{name:>12}: steps to 90 % on the {len(common)} scenes all policies reached: "
            f"{np.mean(vals):.0f}; mean planning {np.mean(plan_ms):.1f} ms"
        )


if __name__ == "__main__":
    main()
