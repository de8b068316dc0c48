"""``python -m cso_tutorial evaluate``: the CSO paper's comparisons, reproduced in one command.

``--sensor`` picks the regime: ``depth`` (default: our stand-in for the paper's simulated
experiments and its comparison regime, the LIMO's depth camera as a 67.9-degree, 3 m fan, where
the goal choice matters) or ``lidar`` (the CSO paper's real robot, a 360-degree YDLIDAR X2L).
``--episodes N`` runs every scene from ``N`` start poses (default 3): episode 0 from the plan's
start, episodes 1 .. N-1 from seeded random starts that depend on the scene and the episode
index only, so every policy starts episode ``k`` from the same pose.

Every option is checked before any episode runs: ``--scenes`` (1 to the split's size),
``--episodes``, ``--workers`` and ``--max-steps`` (integers >= 1), the policies, the map files,
the ``--out`` folder (writable, with free space) and, when resuming, its tables' columns and its
regime (one folder holds one regime).

``--backend ray`` runs the episodes on Ray instead of a pool of local processes, with the same
rows: a local Ray instance of ``--workers`` CPUs, or with ``--ray-address`` (``auto`` or
``HOST:PORT`` after ``ray start``) a cluster, ``--workers`` episodes at once on its nodes. It needs
the optional extra ``pip install 'cso_tutorial[ray]'``, checked with the other options.
"""

from __future__ import annotations

import argparse
import json
import re
import time
from pathlib import Path

from ..files import atomic_write_text, check_output_dir, folder_lock
from ..parallel import BACKENDS, check_backend
from .explore import add_sensor_argument
from .provenance import command_line

DEFAULT_POLICIES = ("cso", "greedy-dist", "greedy-info", "random")


def write_gifs(tasks, out: Path, policies) -> list[Path]:
    """One GIF per policy on the same scene (the first middle scene, else the first one)."""
    from ..exploration import make_config, make_policy, run_episode
    from ..exploration.env import ExplorationEnv
    from ..exploration.render import write_gif

    scene = next((t for t in tasks if t.category == "middle"), tasks[0])
    plan = scene.floorplan()
    paths = []
    for policy in policies:
        config = make_config(max_steps=scene.max_steps, sensor=scene.sensor)
        env = ExplorationEnv(plan=plan, config=config)
        result = run_episode(env, make_policy(policy, seed=0), seed=0, record_frames=True)
        paths.append(
            write_gif(
                result.frames, out / "gifs" / f"{policy}_{scene.scene}.gif", max_frames=30, dpi=50
            )
        )
    return paths


def previous_runs(out: Path) -> list[dict]:
    """The runs recorded in ``out/run.json`` before this one (each a dict with its command),
    oldest first: a folder filled by several commands (another policy added later, say) keeps
    every command that wrote to it. Empty when there is no readable ``run.json``."""
    path = out / "run.json"
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(old, dict):
        return []
    runs = old.get("runs")
    if isinstance(runs, list):
        return [r for r in runs if isinstance(r, dict)]
    return [{k: v for k, v in old.items() if k != "runs"}] if "command" in old else []


def check_counts(args: argparse.Namespace) -> None:
    """``--episodes`` and ``--workers`` must be >= 1, ``--max-steps`` too when given.

    Raises:
        ValueError: naming the option and the value.
    """
    for option, value in (
        ("--episodes", args.episodes),
        ("--workers", args.workers),
        ("--max-steps", args.max_steps),
    ):
        if value is not None and value < 1:
            raise ValueError(f"{option} must be an integer >= 1, got {value}")


def check_backend_options(args: argparse.Namespace) -> None:
    """``--backend`` must be able to run here (``ray``: its optional extra installed), and
    ``--ray-address`` comes with ``--backend ray`` only.

    Raises:
        ValueError: naming the option.
    """
    backend = args.backend or "process"
    check_backend(backend, option="--backend")
    if args.ray_address is not None and backend != "ray":
        raise ValueError("--ray-address needs --backend ray")


#: Names ``--checkpoint`` registered in this process, and their folders.
_CHECKPOINTS: dict[str, str] = {}
#: A policy name ``--checkpoint`` accepts: it names files in ``--out``, so it is no path.
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")


def register_checkpoints(specs: list[str] | None) -> list[str]:
    """Register each ``NAME=DIR`` of ``--checkpoint`` as a policy: the CSO checkpoint in
    ``DIR`` under the name ``NAME``; returns the names.

    Raises:
        ValueError: a spec without ``=``, a name that is not an identifier (letters, digits,
            ``-`` and ``_``, a letter or digit first), an already registered name (other than by
            an earlier spec), or a folder without a checkpoint, before any episode runs.
    """
    import functools

    from ..cso.policy import make_cso_policy
    from ..exploration.policies import POLICIES, register_policy

    names = []
    for spec in specs or []:
        name, sep, folder = spec.partition("=")
        if not sep or not name or not folder:
            raise ValueError(f"--checkpoint must be NAME=DIR, got {spec!r}")
        if not NAME.fullmatch(name):
            raise ValueError(
                f"--checkpoint {spec}: the name {name!r} must be letters, digits, '-' and '_' "
                "(a letter or digit first): it names the policy's files in --out"
            )
        again = _CHECKPOINTS.get(name) == str(Path(folder).resolve())  # same call, same process
        if (name in POLICIES and not again) or name in names:
            raise ValueError(f"--checkpoint: the name {name!r} is taken; choose another")
        if not (Path(folder) / "config.json").is_file():
            raise ValueError(f"--checkpoint {spec}: no CSO checkpoint in {folder} (config.json)")
        register_policy(name, functools.partial(make_cso_policy, checkpoint=folder))
        _CHECKPOINTS[name] = str(Path(folder).resolve())
        names.append(name)
    return names


def evaluate(args: argparse.Namespace) -> int:
    from ..evaluation.report import write_report
    from ..evaluation.runner import (
        check_folder_sensor,
        check_results_folder,
        check_settings,
        drop_policies,
        make_tasks,
        run_settings,
        run_tasks,
    )
    from ..exploration.policies import policy_names
    from ..exploration.scenes import scenes

    check_counts(args)
    check_backend_options(args)
    named = register_checkpoints(args.checkpoint)
    policies = args.policies or [p for p in DEFAULT_POLICIES if p in policy_names()]
    policies = list(policies) + [n for n in named if n not in policies]
    split = [] if args.split == "none" else scenes(args.split)
    if args.scenes is not None:
        if not split:
            raise ValueError("--scenes: --split none has no scenes to take the first N of")
        if not 1 <= args.scenes <= len(split):
            raise ValueError(
                f"--scenes must be between 1 and {len(split)} (the {args.split} split's "
                f"size), got {args.scenes}"
            )
        split = split[: args.scenes]
    tasks = make_tasks(
        policies,
        split,
        args.maps,
        args.episodes,
        args.max_steps,
        args.sensor,
        coverage_goal=args.coverage_goal,
    )
    settings = run_settings(tasks)  # loads every checkpoint: a bad one fails before any work
    out = check_output_dir(args.out, "--out")  # after the inputs: a typo leaves no folder
    check_results_folder(out)
    check_folder_sensor(out, args.sensor)
    unknown = sorted(set(args.replace or ()) - set(policies))
    if unknown:
        raise ValueError(f"--replace {unknown}: not among the policies evaluated now")
    check_settings(out, settings, ignore_policies=args.replace or ())
    with folder_lock(out, "evaluate"):
        if args.replace:
            dropped = drop_policies(out, args.replace)
            print(f"--replace: dropped {dropped} earlier episodes of {', '.join(args.replace)}")
        t0 = time.perf_counter()
        ran = run_tasks(
            tasks,
            out,
            workers=args.workers,
            settings=settings,
            backend=args.backend or "process",
            address=args.ray_address,
        )
        wall = time.perf_counter() - t0
        files = write_report(out)
        if not args.no_gifs:
            files += write_gifs(tasks, out, policies)
        write_run_record(args, out, policies, split, tasks, ran, wall)
    print(f"{ran} episodes run ({len(tasks) - ran} already done) in {wall:.0f} s")
    print((out / "by_category.md").read_text())
    print((out / "planning_time.md").read_text())
    for f in files:
        print(f"wrote {f}")
    return 0


def write_run_record(args, out: Path, policies, split, tasks, ran: int, wall: float) -> None:
    """``out/run.json``: this command and what it ran, after the earlier runs' records."""
    meta = {
        "command": command_line(args),
        "policies": list(policies),
        "split": args.split,
        "scenes": len(split),
        "maps": [str(m) for m in args.maps],
        "sensor": args.sensor,
        "episodes_per_scene": args.episodes,
        "coverage_goal": args.coverage_goal,
        "start_poses": "episode 0: the plan's start; 1 .. N-1: seeded random (start_pose)",
        "tasks": len(tasks),
        "ran_now": ran,
        "wall_s_this_run": round(wall, 1),
        "workers": args.workers,
    }
    meta["runs"] = previous_runs(out) + [dict(meta)]
    atomic_write_text(out / "run.json", json.dumps(meta, indent=2) + "\n")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="every policy on every scene of a split: tables, curves")
    p.add_argument("--policies", nargs="+", help=f"default: {' '.join(DEFAULT_POLICIES)}")
    p.add_argument(
        "--checkpoint",
        action="append",
        metavar="NAME=DIR",
        help="also evaluate the CSO checkpoint in DIR, as the policy NAME (repeatable)",
    )
    p.add_argument(
        "--replace",
        nargs="+",
        metavar="POLICY",
        help="drop these policies' earlier episodes from --out first, so they run again "
        "(a retrained checkpoint under the same name)",
    )
    p.add_argument("--split", default="test", choices=("train", "val", "test", "none"))
    p.add_argument(
        "--scenes", type=int, help="only the first N scenes of the split (1 to its size)"
    )
    p.add_argument("--maps", nargs="*", default=[], help="extra map files (ROS YAML or image)")
    add_sensor_argument(p, default="depth")
    p.add_argument(
        "--episodes",
        type=int,
        default=3,
        help="start poses per policy and scene (>= 1; default 3): episode 0 from the plan's "
        "start, the others from seeded random starts shared by all policies",
    )
    p.add_argument(
        "--max-steps",
        type=int,
        help="local-step budget, >= 1 (default: by regime and size category)",
    )
    p.add_argument(
        "--coverage-goal",
        type=float,
        help="coverage that ends an episode, in (0, 1] (default the env's 0.98; 1: run to the "
        "step budget or until no reachable frontier is left, the coverage at the budget)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="episodes at once (>= 1): worker processes, or Ray actors with --backend ray",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        help="where the episodes run, with the same results: process (default; a pool on this "
        "machine) or ray (the optional extra cso_tutorial[ray])",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        help="with --backend ray: the cluster to run on (auto, or HOST:PORT of `ray start "
        "--head`); default a local Ray instance",
    )
    p.add_argument("--out", default="out/evaluation")
    p.add_argument("--no-gifs", action="store_true", help="skip the GIF per policy")
    p.set_defaults(func=evaluate)
