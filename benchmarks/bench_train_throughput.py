"""Decisions of experience per training hour, end to end, for train-cso's two ways to learn.

1. **PPO** (``--rollouts model``, the greedy-mix prior, the time reward, 4 epochs per update):
   short runs from the same seed (the same transitions) with 1 worker, 2 workers, and 2 workers
   plus 2 torch threads in the update (``--update-threads 2``); decisions per hour = transitions /
   wall time of the updates (rollouts, PPO epochs and the pool).
2. **The blend search** (``--search-generations``): model decisions per hour over one
   generation, 2 workers (validation in the pymunk env excluded).

Prints both figures and the 2-worker speed-up. Run it on an otherwise idle machine:

    python benchmarks/bench_train_throughput.py [--episodes 16] [--settings 1x1 2x1 2x2]
        [--no-search]

``--settings WxT`` runs only those PPO settings (W workers, T update threads). To set two
versions of the library side by side in one sitting, run the script twice with ``PYTHONPATH``
pointing at each checkout (the script only uses the training API both share).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from cso_tutorial.cso.actor import ActorConfig  # noqa: E402
from cso_tutorial.cso.agents import CsoAgentConfig  # noqa: E402
from cso_tutorial.cso.train import TrainConfig, default_agent, train  # noqa: E402


def ppo_rate(workers: int, episodes: int, out: Path, threads: int) -> tuple[int, float]:
    agent = default_agent()
    agent.actor = ActorConfig(prior="greedy-mix")
    config = TrainConfig(
        episodes=episodes,
        rollouts="model",
        reward="time",
        sensor="depth",
        max_local_steps=1500,
        val_every=0,
        workers=workers,
        update_threads=threads,
        agent=agent,
    )
    config.ppo.update_epochs = 4
    run = train(config, out / f"ppo-{workers}-{threads}", progress=False)
    with (run / "train_log.csv").open() as f:
        log = list(csv.DictReader(f))
    return sum(int(r["samples"]) for r in log), float(log[-1]["seconds"])


def search_rate(out: Path) -> tuple[int, float]:
    config = TrainConfig(
        episodes=0,
        val_every=0,
        search_generations=1,
        sensor="depth",
        workers=2,
        dagger_val_scenes=1,
        agent=CsoAgentConfig(actor=ActorConfig(prior="greedy-mix")),
    )
    run = train(config, out / "search", progress=False)
    rows = json.loads((run / "config.json").read_text())["search"]
    generation = next(r for r in rows if r["generation"] == 1)
    return int(generation["decisions"]), float(generation["seconds"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16, help="PPO episodes per run")
    parser.add_argument(
        "--settings",
        nargs="+",
        default=["1x1", "2x1", "2x2"],
        help="PPO settings WORKERSxTHREADS (default 1x1 2x1 2x2)",
    )
    parser.add_argument("--no-search", action="store_true", help="skip the blend search")
    args = parser.parse_args()
    try:
        settings = [tuple(int(v) for v in s.split("x")) for s in args.settings]
    except ValueError:
        parser.error(f"--settings must be WORKERSxTHREADS, e.g. 2x2; got {args.settings}")
    import cso_tutorial

    print(f"cso_tutorial from {Path(cso_tutorial.__file__).parent}; load {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        rates = {}
        for workers, threads in settings:
            n, s = ppo_rate(workers, args.episodes, out, threads)
            rates[workers, threads] = 3600 * n / s
            print(
                f"PPO, {workers} worker(s), {threads} update thread(s): {n} decisions in "
                f"{s:.1f} s = {rates[workers, threads]:,.0f}/h"
            )
        if {(1, 1), (2, 1), (2, 2)} <= set(rates):
            print(f"PPO speed-up with 2 workers: {rates[2, 1] / rates[1, 1]:.2f}x")
            print(f"... and with 2 update threads as well: {rates[2, 2] / rates[1, 1]:.2f}x")
        if args.no_search:
            return
        n, s = search_rate(out)
        print(f"blend search, 2 workers: {n} model decisions in {s:.1f} s = {3600 * n / s:,.0f}/h")


if __name__ == "__main__":
    main()
