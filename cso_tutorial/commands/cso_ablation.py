"""``cso-ablation``: how each part of the CSO learning recipe moves the validation result.

Every row is one ``train-cso`` run (one training seed, stated) in ``--runs/<row>``, evaluated on
the validation split (the 29 validation scenes from the plan's start, depth regime) beside
Greedy-Info and Greedy-Dist with ``evaluate --checkpoint``; the table gives each row's reward,
decisions of experience (PPO transitions plus labelled or imitated decisions), training wall time
and the paired difference of steps to 95 % coverage to Greedy-Info (per-scene, bootstrap 95 %
interval). Test scenes are never used here.

A row already trained (:func:`finished`) is not trained again, one stopped half-way resumes,
and episodes already evaluated are not run again, so the command resumes where it stopped;
``--rows`` picks a subset. The table is ``--out/table.{csv,md}``, the commands are in
``--out/run.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

from ..cso.recipes import COMMON as RECIPE_COMMON
from ..cso.recipes import RECIPES
from ..files import atomic_write_text, check_output_dir
from .provenance import command_line

#: Every row's ``train-cso`` command starts with the recipe's common part and this.
COMMON = [*RECIPE_COMMON, "--no-progress"]
#: row name -> (what it tests, train-cso arguments): the named recipes (:mod:`~..cso.recipes`).
ROWS = RECIPES
BASELINES = ("greedy-info", "greedy-dist")
TABLE_COLUMNS = [
    "row",
    "what",
    "reward",
    "decisions",
    "train_wall_s",
    "steps_to_95_vs_greedy_info",
    "ci_low",
    "ci_high",
    "verdict",
    "scenes",
]


def _read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def experience(run: Path) -> tuple[int, float]:
    """``(decisions, wall seconds)`` of a finished ``train-cso`` run: PPO transitions, DAgger
    labels, behaviour-cloned decisions and the search's model decisions, and the time of all
    four stages."""
    config = json.loads((run / "config.json").read_text())
    log = _read(run / "train_log.csv")
    decisions = sum(int(r["samples"]) for r in log)
    seconds = float(log[-1]["seconds"]) if log else 0.0
    dagger = config.get("dagger") or []
    if dagger:
        decisions += int(dagger[-1]["labels_total"])
        seconds += float(dagger[-1]["seconds"])
    search = config.get("search") or []
    if search:
        decisions += sum(int(r.get("decisions") or 0) for r in search)
        seconds += max(float(r["seconds"]) for r in search)
    bc = config.get("bc") or {}
    decisions += int(bc.get("bc_decisions", 0))
    seconds += float(bc.get("seconds", 0.0))
    return decisions, seconds


def finished(run: Path) -> bool:
    """Whether the ``train-cso`` run in ``run`` has done all its PPO episodes (a PPO run writes
    ``config.json`` at its first validation already, so that file alone is not enough)."""
    if not (run / "config.json").is_file():
        return False
    episodes = json.loads((run / "config.json").read_text())["train"]["episodes"]
    log = _read(run / "train_log.csv")
    return episodes == 0 or bool(log and int(log[-1]["episodes"]) >= episodes)


def table(runs: Path, val: Path, rows: list[str]) -> list[dict]:
    """One row per trained row of ``rows`` (and the Greedy-Dist reference), from the run
    folders and the validation episodes."""
    from ..evaluation.report import read_csv
    from ..evaluation.stats import paired_difference

    episodes = read_csv(val / "episodes.csv")
    out = []
    for name in [*rows, "greedy-dist"]:
        if name == "greedy-dist":
            what, reward, decisions, seconds = "Greedy-Dist (reference, not learned)", "", 0, 0.0
        else:
            run = runs / name
            if not finished(run):
                continue
            what = ROWS[name][0]
            train = json.loads((run / "config.json").read_text())["train"]
            reward = train["reward"] if train["episodes"] else ""
            decisions, seconds = experience(run)
        try:
            d = paired_difference(episodes, name, "greedy-info", "steps_to_95")
        except ValueError:
            continue
        out.append(
            {
                "row": name,
                "what": what,
                "reward": reward,
                "decisions": decisions,
                "train_wall_s": round(seconds),
                "steps_to_95_vs_greedy_info": round(d.relative, 4),
                "ci_low": round(d.relative_lo, 4),
                "ci_high": round(d.relative_hi, 4),
                "verdict": d.verdict,
                "scenes": d.n_scenes,
            }
        )
    return out


def write_table(out: Path, rows: list[dict]) -> None:
    from ..evaluation.compare import markdown_table

    with (out / "table.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TABLE_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    atomic_write_text(out / "table.md", markdown_table(rows, TABLE_COLUMNS) + "\n")


def _run(argv: list[str]) -> int:
    """Run the sub-command ``argv`` (``train-cso`` or ``evaluate``) in this process, parsed by
    its own module's parser, as ``python -m cso_tutorial`` would (its errors propagate)."""
    from . import evaluate, train_cso

    parser = argparse.ArgumentParser(prog="python -m cso_tutorial")
    sub = parser.add_subparsers(dest="subcommand")
    for module in (train_cso, evaluate):
        module.register(sub)
    args = parser.parse_args(argv)
    args.argv, args.subparser = list(argv), sub.choices[argv[0]]
    return int(args.func(args) or 0)


def cso_ablation(args: argparse.Namespace) -> int:
    main = _run

    rows = args.rows or list(ROWS)
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        raise ValueError(f"--rows: unknown rows {unknown}; allowed: {', '.join(ROWS)}")
    out = check_output_dir(args.out, "--out")
    runs = check_output_dir(args.runs, "--runs")
    val = out / "val"
    commands = []
    for name in rows:
        run = runs / name
        if not finished(run):
            argv = ["train-cso", *COMMON, *ROWS[name][1], "--seed", str(args.seed)]
            argv += ["--out", str(run)] + (["--resume"] if run.exists() else [])
            t0 = time.perf_counter()
            if main(argv) != 0:
                raise ValueError(f"row {name}: train-cso failed")
            commands.append({"row": name, "argv": argv, "wall_s": time.perf_counter() - t0})
    trained = [n for n in rows if finished(runs / n)]
    argv = ["evaluate", "--split", "val", "--scenes", str(args.val_scenes), "--episodes", "1"]
    argv += ["--sensor", "depth"]
    argv += ["--policies", *BASELINES, "--workers", str(args.workers), "--no-gifs"]
    argv += ["--out", str(val)]
    for name in trained:
        argv += ["--checkpoint", f"{name}={runs / name}"]
    if main(argv) != 0:
        raise ValueError("the validation evaluation failed")
    # The table holds every finished row, not only those of --rows (their episodes stay in
    # val/episodes.csv from the runs before).
    result = table(runs, val, [n for n in ROWS if finished(runs / n)])
    write_table(out, result)
    meta_path = out / "run.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"runs": []}
    meta["runs"].append(
        {"command": command_line(args), "trained": commands, "evaluate": argv, "rows": rows}
    )
    atomic_write_text(meta_path, json.dumps(meta, indent=2) + "\n")
    print((out / "table.md").read_text())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cso-ablation", help="train each part of the CSO recipe and compare on validation"
    )
    p.add_argument("--rows", nargs="+", help=f"rows to run (default all: {', '.join(ROWS)})")
    p.add_argument("--out", default="data/results/cso_ablation", help="table folder")
    p.add_argument("--runs", default="runs/cso_ablation", help="training runs folder")
    p.add_argument("--seed", type=int, default=0, help="training seed of every row (default 0)")
    p.add_argument("--workers", type=int, default=2, help="evaluation workers (default 2)")
    p.add_argument(
        "--val-scenes", type=int, default=29, help="validation scenes evaluated (default all 29)"
    )
    p.set_defaults(func=cso_ablation)
