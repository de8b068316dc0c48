"""A pilot, not a result: does imitating the oracle (DAgger) move the CSO actor past Greedy-Info?

One seed, a handful of scenes, depth regime. The actor starts at Greedy-Info (the residual
prior); round 1 labels the states the learner visits with the oracle's choices, round 2 the
states of the retrained learner; after each round the actor is fitted to all labels so far.
Then the learner and Greedy-Info explore validation scenes from the plan's start in the pymunk
env; the script prints steps to 95 % of both, per scene, and the labelling cost.

    python benchmarks/pilot_dagger_oracle.py [--train 4] [--val 6] [--rounds 2]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from cso_tutorial.cso.actor import ActorConfig  # noqa: E402
from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig  # noqa: E402
from cso_tutorial.cso.imitation import (  # noqa: E402
    behaviour_cloning,
    collect_dagger,
    merge_demos,
)
from cso_tutorial.exploration import (  # noqa: E402
    ExplorationEnv,
    GreedyInfoPolicy,
    make_config,
    run_episode,
)
from cso_tutorial.exploration.oracle import OraclePolicy  # noqa: E402
from cso_tutorial.exploration.policies import GlobalPolicy  # noqa: E402
from cso_tutorial.exploration.scenes import scenes  # noqa: E402


class ActorPolicy(GlobalPolicy):
    """The actor's deterministic choice, as a global policy."""

    name = "actor"

    def __init__(self, agent: CsoAgent) -> None:
        super().__init__()
        self.agent = agent

    def select(self, obs, info) -> int:
        keys = ("nodes", "node_mask", "edges", "action_mask")
        return self.agent.act({k: obs[k] for k in keys})


def steps_to_95(env, policy) -> int | None:
    return run_episode(env, policy, seed=0).summary()["steps_to_95"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=4, help="middle training scenes")
    parser.add_argument("--val", type=int, default=6, help="middle validation scenes")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(0)
    cfg = make_config(sensor="depth", map_channels=False)
    env = ExplorationEnv(plan=None, category="middle", config=cfg)
    agent = CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-info")))
    episodes = [(s.floorplan(), 100 + k) for k, s in enumerate(scenes("train", ["middle"]))]
    data, t0 = [], time.perf_counter()
    for r in range(args.rounds):
        part = collect_dagger(env, agent, OraclePolicy(), episodes[: args.train], generator=gen)
        agree = float((part["driven"] == part["actions"]).float().mean())
        data.append(part)
        fit = behaviour_cloning(agent, merge_demos(*data), epochs=30, generator=gen)
        print(
            f"round {r + 1}: {len(part['actions'])} oracle labels, learner agreed with "
            f"{agree:.2f} of them; fit accuracy {fit['bc_accuracy']:.2f} on "
            f"{fit['bc_decisions']} labels; {time.perf_counter() - t0:.0f} s so far"
        )
    diffs = []
    for scene in scenes("val", ["middle"])[: args.val]:
        plan = scene.floorplan()
        a = steps_to_95(ExplorationEnv(plan=plan, config=cfg), ActorPolicy(agent))
        b = steps_to_95(ExplorationEnv(plan=plan, config=cfg), GreedyInfoPolicy())
        diffs.append(None if a is None or b is None else a - b)
        print(f"{scene.name}: learner {a}, Greedy-Info {b} local steps to 95 %")
    ok = [d for d in diffs if d is not None]
    print(f"mean difference learner - Greedy-Info: {np.mean(ok):+.1f} steps over {len(ok)} scenes")


if __name__ == "__main__":
    main()
