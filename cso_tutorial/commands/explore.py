"""``python -m cso_tutorial explore``: one exploration episode, measured and animated.

``--sensor lidar|depth`` picks the regime (lidar: the CSO paper's real robot; depth, the
default of every command: a depth camera, our stand-in for its simulated experiments and the
comparison regime).

Writes ``DIR/coverage.csv`` (step, explored_m2, coverage, path_m: one row per local step),
``DIR/summary.json`` (policy, map, steps, final_coverage, steps_to_90, path_to_90_m,
mean_planning_ms, p95_planning_ms, and a few more), ``DIR/exploration.gif`` (map, trajectory,
frontiers, current goal) and ``DIR/coverage.png``. Bad input (a missing or unreadable map, an
unknown policy, a start pose in a wall, an output folder that cannot be written) fails with one
clear line before anything runs; every file is written whole or not at all.

The command reads as its steps: :func:`check_inputs`, :func:`run_measured_episode`,
:func:`write_outputs`, :func:`print_summary`.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from ..exploration.config import DEFAULT_SENSOR
from ..files import (
    atomic_open,
    atomic_savefig,
    atomic_write_text,
    check_output_dir,
    folder_lock,
)
from ..world.generate import CATEGORIES
from ..world.robots import LIMO
from .maps import DEFAULT_MAP, add_map_arguments, plan_from_args

CSV_COLUMNS = ("step", "explored_m2", "coverage", "path_m")
DEFAULT_OUT = "out/explore"
#: The default of ``explore`` without ``--policy``: Greedy-Dist, or the shipped CSO checkpoint in
#: a regime where the shipped test results (``data/results/exploration/<regime>/paired.csv``)
#: say CSO needs fewer steps to 95 % than Greedy-Info (the paired interval excluding zero).
FALLBACK_POLICY, LEARNED_POLICY = "greedy-dist", "cso"


def add_sensor_argument(p: argparse.ArgumentParser, default: str = DEFAULT_SENSOR) -> None:
    """``--sensor lidar|depth``: the exploration regime of ``explore`` (default
    :data:`~cso_tutorial.exploration.config.DEFAULT_SENSOR`, as every command's)."""
    from ..exploration.env import REGIMES

    p.add_argument(
        "--sensor",
        default=default,
        choices=tuple(REGIMES),
        help=f"regime (default {default}): lidar (the CSO paper's real robot, a 360-degree "
        "YDLIDAR X2L) or depth (a stand-in for the paper's simulated experiments: a "
        "67.9-degree, 3 m depth fan)",
    )


def cso_beats_greedy_info(sensor: str) -> bool:
    """Whether the shipped results of regime ``sensor`` have CSO better than Greedy-Info in
    steps to 95 % over all scenes (False when the file or the row is missing)."""
    from ..evaluation.report import read_csv
    from ..settings import data_dir

    path = data_dir() / "results" / "exploration" / sensor / "paired.csv"
    if not path.is_file():
        return False
    return any(
        r["policy"] == LEARNED_POLICY
        and r["baseline"] == "greedy-info"
        and r["category"] == "all"
        and r["metric"] == "steps_to_95"
        and r["verdict"] == "better"
        for r in read_csv(path)
    )


def default_policy(sensor: str = DEFAULT_SENSOR) -> str:
    """CSO where it is registered and beats Greedy-Info in regime ``sensor``
    (:func:`cso_beats_greedy_info`), else Greedy-Dist."""
    from ..exploration.policies import policy_names

    if LEARNED_POLICY in policy_names() and cso_beats_greedy_info(sensor):
        return LEARNED_POLICY
    return FALLBACK_POLICY


def write_coverage_csv(result, path: Path) -> Path:
    """The coverage curve, one row per local step (columns :data:`CSV_COLUMNS`)."""
    with atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for row in zip(
            result.step, result.explored_m2, result.coverage, result.path_m, strict=True
        ):
            w.writerow([int(row[0]), f"{row[1]:.4f}", f"{row[2]:.5f}", f"{row[3]:.4f}"])
    return path


def check_inputs(args: argparse.Namespace):
    """Everything that can be wrong with the input, checked before any work.

    Returns:
        ``(policy name, floor plan, output folder)``.
    """
    from ..exploration.policies import check_policy_name

    name = check_policy_name(args.policy or default_policy(args.sensor))
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps must be >= 1, got {args.max_steps}")
    plan = plan_from_args(args, LIMO)
    out = check_output_dir(args.out)  # last: a bad input leaves no folder behind
    return name, plan, out


def run_measured_episode(name: str, plan, args: argparse.Namespace):
    """One episode of policy ``name`` on ``plan``, with a progress bar (off: ``--no-progress``)."""
    from tqdm import tqdm

    from ..exploration.env import ExplorationEnv, make_config, step_budget
    from ..exploration.metrics import run_episode
    from ..exploration.policies import make_policy

    policy = make_policy(name, seed=args.seed)
    config = make_config(
        max_steps=args.max_steps,
        map_channels=getattr(policy, "needs_map", False),
        sensor=getattr(args, "sensor", DEFAULT_SENSOR),
    )
    env = ExplorationEnv(plan=plan, config=config)
    bar = tqdm(
        total=step_budget(env.config, plan),
        unit="step",
        desc=f"{name} on {plan.name}",
        leave=False,
        disable=args.no_progress,
    )
    done = [0]

    def progress(info: dict) -> None:
        bar.update(info["steps"] - done[0])
        done[0] = info["steps"]
        bar.set_postfix(coverage=f"{info['coverage']:.1%}")

    try:
        return run_episode(env, policy, seed=args.seed, record_frames=True, on_step=progress)
    finally:
        bar.close()


def episode_summary(result, plan, args: argparse.Namespace) -> dict:
    """``summary.json``: the episode's metrics, the map it ran on and the seed."""
    summary = result.summary()
    if args.map:
        summary["map"] = str(args.map)
    elif getattr(args, "category", None):
        summary["map"] = f"generated:{args.category}:{args.seed}"
    else:
        summary["map"] = f"data/{DEFAULT_MAP}"
    summary["map_name"] = plan.name
    summary["start"] = [round(float(v), 4) for v in plan.start]
    summary["seed"] = args.seed
    return summary


def write_outputs(result, summary: dict, name: str, plan, out: Path) -> list[Path]:
    """The coverage CSV, the summary, the coverage plot and the GIF, each written atomically."""
    from ..exploration.render import plot_coverage, write_gif

    files = [write_coverage_csv(result, out / "coverage.csv")]
    files.append(atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n"))
    ax = plot_coverage([result])
    ax.set_title(f"{name} on {plan.name}")
    files.append(atomic_savefig(ax.figure, out / "coverage.png", dpi=100, bbox_inches="tight"))
    _close(ax.figure)
    files.append(write_gif(result.frames, out / "exploration.gif"))
    return files


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def print_summary(s: dict, name: str, plan, files: list[Path]) -> None:
    """The episode in a few lines, then the files written."""
    print(f"policy:         {name}")
    print(f"regime:         {s.get('sensor', 'lidar')}")
    print(
        f"map:            {s['map']} ({plan.traversable_area_m2:.1f} m^2 explorable, "
        f"{plan.size_category})"
    )
    print(
        f"steps:          {s['steps']} local steps, {s['decisions']} decisions ({s['termination']})"
    )
    print(
        f"coverage:       {s['final_coverage']:.3f}; 90 % after {s['steps_to_90']} steps, "
        f"{s['path_to_90_m']} m"
    )
    print(f"path:           {s['path_m']:.1f} m")
    print(
        f"planning time:  mean {s['mean_planning_ms']:.1f} ms, p95 {s['p95_planning_ms']:.1f} "
        f"ms per decision"
    )
    for f in files:
        print(f"wrote:          {f}")


def explore(args: argparse.Namespace) -> int:
    name, plan, out = check_inputs(args)
    with folder_lock(out, "explore"):  # two runs into one folder: the second is refused
        result = run_measured_episode(name, plan, args)
        summary = episode_summary(result, plan, args)
        files = write_outputs(result, summary, name, plan, out)
    print_summary(summary, name, plan, files)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from ..exploration.policies import policy_names

    p = sub.add_parser(
        "explore",
        help="explore a map with a global policy: coverage CSV, summary, GIF",
        description="One exploration episode: a global policy picks frontier goals, the FMM "
        "local policy drives a LIMO there, mapping with its 360-degree lidar (--sensor lidar, "
        "the CSO paper's real robot) or its depth camera (--sensor depth, the paper's simulated "
        "experiments).",
    )
    where = p.add_mutually_exclusive_group()
    add_map_arguments(p, where)
    where.add_argument(
        "--category", choices=CATEGORIES, help="explore a generated floor plan of this size instead"
    )
    p.add_argument(
        "--seed",
        type=int,
        default=1,
        help="episode seed (and floor-plan seed with --category; default 1)",
    )
    p.add_argument(
        "--policy",
        help=f"one of {', '.join(policy_names())} (default: {LEARNED_POLICY} in a regime where "
        f"its shipped test results beat Greedy-Info, else {FALLBACK_POLICY})",
    )
    add_sensor_argument(p)
    p.add_argument(
        "--max-steps",
        type=int,
        help="local-step budget (default: by regime and size category, see STEP_BUDGETS)",
    )
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=explore)
