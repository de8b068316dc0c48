"""CSO planning time per global decision on a large map, against Greedy-Dist on the same states.

Both policies are timed on the same work: one episode, driven by ``--driver``, records its
decision states (observation and info); then each policy selects a frontier in every recorded
state, ``--repeats`` timed passes each (after one untimed warm-up pass), the passes alternating
between the policies so that both see the same machine conditions. A decision's selection time is
its median over the passes.

A decision's planning time is the env's state part (frontiers, entropy, FMM from the robot,
valid-range mask; the same work whichever policy decides, measured once while recording) plus the
policy's selection (for CSO: the graph tensors, the GNN actor and the masked arg-max; the critic
is not run at inference). The critic's map channels are switched off, as no policy needs them at
inference. The CSO paper's Table 1: Greedy 0.015 s, CSO 0.024 s per decision.

    python benchmarks/bench_cso_planning.py [--map data/maps/large-1.yaml] [--checkpoint DIR]
"""

from __future__ import annotations

import argparse
import copy

import numpy as np
import torch

from cso_tutorial.cso.policy import CsoPolicy, default_checkpoint
from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy
from cso_tutorial.settings import data_dir
from cso_tutorial.world import load_map

POLICIES = ("greedy-dist", "cso")


def record_decisions(env: ExplorationEnv, policy, seed: int) -> tuple[list, float]:
    """The decision states ``(obs, info)`` of one episode of ``policy``, and its final coverage."""
    obs, info = env.reset(seed=seed)
    policy.reset()
    states = []
    while np.asarray(obs["action_mask"]).any():
        states.append((copy.deepcopy(obs), copy.deepcopy(info)))
        action, _ = policy.act(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return states, float(info["coverage"])


def time_selections(policies: dict, states: list, repeats: int) -> dict[str, np.ndarray]:
    """Selection times, ms, ``(repeats, len(states))`` per policy, on the same states."""
    for policy in policies.values():  # warm-up: first calls pay for allocations and caches
        policy.reset()
        for obs, info in states:
            policy.act(obs, info)
    ms = {name: np.empty((repeats, len(states))) for name in policies}
    for r in range(repeats):
        for name, policy in policies.items():
            policy.reset()
            for k, (obs, info) in enumerate(states):
                _, ms[name][r, k] = policy.act(obs, info)
    return ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=str(data_dir() / "maps" / "large-1.yaml"))
    parser.add_argument("--checkpoint", default=str(default_checkpoint()))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--driver", choices=POLICIES, default="cso", help="the policy whose episode is recorded"
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed passes per policy")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    torch.set_num_threads(1)

    plan = load_map(args.map)
    env = ExplorationEnv(plan=plan, config=make_config(sensor="lidar", map_channels=False))
    policies = {
        name: CsoPolicy(args.checkpoint) if name == "cso" else make_policy(name, seed=args.seed)
        for name in POLICIES
    }
    states, coverage = record_decisions(env, policies[args.driver], args.seed)
    if not states:
        raise SystemExit(f"{args.map}: the episode has no decision to time")
    state_ms = np.array([info["planning_ms"] for _, info in states])
    print(
        f"map {args.map}: {plan.shape[1]} x {plan.shape[0]} cells, "
        f"{plan.traversable_area_m2:.0f} m^2 ({plan.size_category}); the {len(states)} decision "
        f"states of one {args.driver} episode (coverage {coverage:.3f}), {args.repeats} timed "
        "passes per policy"
    )
    select = {
        name: np.median(ms, axis=0)
        for name, ms in time_selections(policies, states, args.repeats).items()
    }
    print(
        f"{'policy':>12} {'decisions':>9} {'state ms':>9} {'select ms':>10} "
        f"{'mean ms':>8} {'p95 ms':>8}"
    )
    means = {}
    for name in POLICIES:
        decision_ms = state_ms + select[name]
        means[name] = decision_ms.mean()
        print(
            f"{name:>12} {decision_ms.size:>9} {state_ms.mean():>9.2f} "
            f"{select[name].mean():>10.2f} {means[name]:>8.2f} "
            f"{np.percentile(decision_ms, 95):>8.2f}"
        )
    print(
        f"CSO / Greedy-Dist mean planning time on the same states: "
        f"{means['cso'] / means['greedy-dist']:.2f} (selection alone: "
        f"{select['cso'].mean() / select['greedy-dist'].mean():.2f}; the CSO paper's Table 1: "
        f"0.024 / 0.015 = 1.60); target CSO <= 24 ms: "
        f"{'PASS' if means['cso'] <= 24.0 else 'FAIL'}"
    )


if __name__ == "__main__":
    main()
