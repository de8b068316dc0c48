"""The CSO paper's Table 1 (planning time per decision) on identical decision states.

Greedy-Info drives one episode per scene (the first ``--scenes`` small test scenes by default)
and every decision's ``(obs, info)`` is recorded; every registered policy then decides on exactly
those states (:mod:`cso_tutorial.evaluation.planning_replay`). A learned policy whose checkpoint
is missing runs on freshly initialised weights of its default architecture (marked); the oracle
is skipped (it needs the live env).

    python benchmarks/bench_planning_table.py [--scenes 1] [--sensor depth]
        [--categories small] [--max-decisions N] [--max-steps N] [--repeats 3]
        [--policies ...] [--out FOLDER]

``--out FOLDER`` writes ``table.md`` (the table printed), ``times.csv`` (one row per policy:
the paper's row and figure, our mean, median and p95 selection ms, with the shared state part,
the states, the note), ``pairs.csv`` (each pair of the paper's rows: its order and ours) and
``run.json`` (the command, scenes, states, wall time and load average). The shipped table,
``data/results/exploration/planning_replay/``, is made by

    python benchmarks/bench_planning_table.py --categories large --scenes 3 --repeats 3 \
        --out data/results/exploration/planning_replay

Wall times on a shared machine vary with its load; one torch thread.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from cso_tutorial.evaluation.planning_replay import (  # noqa: E402
    TIMES_COLUMNS,
    paper_pairs,
    planning_table,
    record_states,
    time_policies,
    times_rows,
)
from cso_tutorial.exploration.env import REGIMES  # noqa: E402
from cso_tutorial.exploration.scenes import scenes as split_scenes  # noqa: E402
from cso_tutorial.files import atomic_open, atomic_write_text  # noqa: E402


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=1, help="test scenes (default 1)")
    parser.add_argument("--categories", nargs="+", default=["small"], help="size categories")
    parser.add_argument("--sensor", choices=tuple(REGIMES), default="depth")
    parser.add_argument("--max-decisions", type=int, help="decisions per scene (default all)")
    parser.add_argument("--max-steps", type=int, help="local-step budget (default the env's)")
    parser.add_argument("--repeats", type=int, default=3, help="passes over the states")
    parser.add_argument("--policies", nargs="+", help="policy names (default every one)")
    parser.add_argument("--out", help="also write the table, CSVs and run.json to this folder")
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.error(f"--scenes must be >= 1, got {args.scenes}")
    chosen = split_scenes("test", tuple(args.categories))[: args.scenes]
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    states = record_states(
        chosen, sensor=args.sensor, max_decisions=args.max_decisions, max_steps=args.max_steps
    )
    times = time_policies(states, args.policies, repeats=args.repeats)
    names = ", ".join(s.name for s in chosen)
    table = planning_table(times, sensor=args.sensor, scenes=names)
    print(table)
    wall = time.perf_counter() - t0
    print(f"({wall:.1f} s; load average {os.getloadavg()[0]:.2f})")
    if args.out:
        write_folder(Path(args.out), table, times, argv, names, len(states), wall, args)
        print(f"wrote {args.out}")
    return table


def write_folder(out: Path, table: str, times, argv, names: str, n_states: int, wall, args):
    """``table.md``, ``times.csv``, ``pairs.csv`` and ``run.json`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "table.md", table)
    with atomic_open(out / "times.csv", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TIMES_COLUMNS)
        w.writeheader()
        w.writerows(times_rows(times))
    with atomic_open(out / "pairs.csv", newline="") as f:
        w = csv.writer(f)
        w.writerow(["a", "b", "paper", "ours", "agree"])
        for p in paper_pairs(times):
            w.writerow([p.a, p.b, p.paper, p.ours, p.agree])
    cmd = sys.argv[1:] if argv is None else list(argv)
    run = {
        "command": " ".join(["python", "benchmarks/bench_planning_table.py", *cmd]),
        "sensor": args.sensor,
        "scenes": names,
        "states": n_states,
        "repeats": args.repeats,
        "wall_s": round(wall, 1),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "torch_threads": torch.get_num_threads(),
    }
    atomic_write_text(out / "run.json", json.dumps(run, indent=1) + "\n")


if __name__ == "__main__":
    main()
