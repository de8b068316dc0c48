"""Decisions of experience per training hour of the shipped CSO recipe, end to end.

Runs the shipped seed's own ``train-cso`` command (``data/checkpoints/cso/seeds.csv``, the
shipped row) into a temporary folder, timed from the process start to its exit, so the figure
counts everything the recipe does: the blend search in the decision-level model, its
validation in the pymunk env, the initial validation, the PPO fine-tuning with its
validations, the checkpoints. Decisions = the search generations' model decisions
(``search_log.csv``) + the PPO transitions (``train_log.csv``). Prints the end-to-end rate and
each stage's own (its logged seconds, validations included). About 20 minutes; run it on an
otherwise idle machine:

    python benchmarks/bench_recipe_throughput.py [--keep DIR]
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cso_tutorial.settings import data_dir


def shipped_command() -> list[str]:
    """The shipped seed's ``train-cso`` arguments (without ``--out`` and ``--resume``)."""
    with (data_dir() / "checkpoints" / "cso" / "seeds.csv").open() as f:
        row = next(r for r in csv.DictReader(f) if r["shipped"] == "True")
    argv = shlex.split(row["command"])[3:]  # after "python -m cso_tutorial"
    out = argv.index("--out")
    del argv[out : out + 2]
    return [a for a in argv if a != "--resume"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", help="train into this (new) folder and keep it")
    args = parser.parse_args()
    argv = shipped_command()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.keep) if args.keep else Path(tmp) / "run"
        cmd = [sys.executable, "-m", "cso_tutorial", *argv, "--out", str(out), "--no-progress"]
        print(f"load {os.getloadavg()[0]:.2f}; {shlex.join(cmd)}")
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
        with (out / "search_log.csv").open() as f:
            search = list(csv.DictReader(f))
        with (out / "train_log.csv").open() as f:
            ppo = list(csv.DictReader(f))
    n_search = sum(int(r["decisions"]) for r in search if r["decisions"])
    s_search = float(search[-1]["seconds"])
    n_ppo = sum(int(r["samples"]) for r in ppo)
    s_ppo = float(ppo[-1]["seconds"])
    total = n_search + n_ppo
    print(f"search: {n_search} decisions in {s_search:.0f} s = {3600 * n_search / s_search:,.0f}/h")
    print(f"PPO: {n_ppo} decisions in {s_ppo:.0f} s = {3600 * n_ppo / s_ppo:,.0f}/h")
    print(f"recipe end to end: {total} decisions in {wall:.0f} s = {3600 * total / wall:,.0f}/h")


if __name__ == "__main__":
    main()
