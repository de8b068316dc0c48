"""Training experience per hour: CSO's sampling policy in the pymunk env and in the decision model.

Runs the same training episodes (``train-cso``'s scenes and reset seeds, an untrained actor with
the Greedy-Info prior, sampled actions, the critic's map channels built as training does) once
with ``--rollouts env`` and once with ``--rollouts model``
(:class:`~cso_tutorial.exploration.decision_model.ModelRolloutEnv`), and prints decisions per
second and per hour of one process, and the ratio. Training uses two such processes.

    python benchmarks/bench_rollouts.py [--episodes 4] [--sensor depth] [--max-local-steps 1000]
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
from cso_tutorial.cso.train import TrainConfig, env_config, scene_for_episode  # noqa: E402
from cso_tutorial.exploration.decision_model import ModelRolloutEnv  # noqa: E402
from cso_tutorial.exploration.factory import make_env  # noqa: E402


def rollouts(env, agent, config, episodes: int) -> tuple[int, float]:
    """Decisions and CPU seconds of ``episodes`` sampled training episodes."""
    gen = torch.Generator().manual_seed(0)
    decisions, t0 = 0, time.process_time()
    for episode in range(episodes):
        plan = scene_for_episode(config, episode).floorplan()
        obs, _ = env.reset(seed=episode, options={"plan": plan})
        done = not np.asarray(obs["action_mask"]).any()
        while not done:
            tobs = {k: torch.as_tensor(np.asarray(v))[None] for k, v in obs.items()}
            with torch.no_grad():
                action = agent.get_action_and_value(tobs, generator=gen)[0]
            obs, _, term, trunc, _ = env.step(int(action[0]))
            decisions += 1
            done = term or trunc or not np.asarray(obs["action_mask"]).any()
    return decisions, time.process_time() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--sensor", default="depth", choices=("lidar", "depth"))
    parser.add_argument("--max-local-steps", type=int, default=1000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    agent = CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-info")))
    config = TrainConfig(sensor=args.sensor)
    print(f"load average {os.getloadavg()[0]:.2f}; {args.sensor} regime, {args.episodes} episodes")
    rates = {}
    for name in ("env", "model"):
        env = make_env(env_config(args.max_local_steps, True, True, args.sensor))
        if name == "model":
            env = ModelRolloutEnv(env)
        n, cpu = rollouts(env, agent, config, args.episodes)
        rates[name] = n / cpu
        print(
            f"{name:>5}: {n} decisions in {cpu:.1f} s CPU: {rates[name]:.1f} decisions/s, "
            f"{3600 * rates[name]:,.0f} per hour per process"
        )
    print(f"model / env: {rates['model'] / rates['env']:.2f}x")


if __name__ == "__main__":
    main()
