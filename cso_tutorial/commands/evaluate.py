"""``python -m cso_tutorial evaluate``: the CSO paper's comparisons, reproduced in one command.

``--sensor`` picks the regime: ``depth`` (default: our stand-in for the paper's simulated
experiments and its comparison regime, the LIMO's depth camera as a 67.9-degree, 3 m fan, where
the goal choice matters) or ``lidar`` (the CSO paper's real robot, a 360-degree YDLIDAR X2L).
``--episodes N`` runs every scene from ``N`` start poses (default 3): episode 0 from the plan's
start, episodes 1 .. N-1 from seeded random starts that depend on the scene and the episode
index only, so every policy starts episode ``k`` from the same pose.

Every flag but ``--out`` and ``--no-gifs`` sets one field of
:class:`~cso_tutorial.evaluation.config.EvaluationConfig` (:data:`OPTIONS`); its help is the
field's docstring and its check the config's own (:mod:`.options`). Every option is checked
before any episode runs: the config's fields (``--scenes`` 1 to the split's size, the counts,
the regime, the backend), then the policies, the map files, the ``--out`` folder (writable, with
free space) and, when resuming, its tables' columns and its regime (one folder holds one regime).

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

from ..evaluation.config import DEFAULT_POLICIES, SPLITS, EvaluationConfig
from ..exploration.env import REGIMES
from ..files import atomic_write_text, check_output_dir, folder_lock
from ..parallel import BACKENDS
from .options import Option, add_options, apply_options, checked
from .provenance import command_line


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


#: The options of ``evaluate``, each a field of :class:`EvaluationConfig`, in the order of
#: its help.
OPTIONS = (
    Option("policies", metavar="POLICY"),
    Option("checkpoint", nargs="append", metavar="NAME=DIR"),
    Option("replace", metavar="POLICY"),
    Option("split", choices=SPLITS),
    Option("scenes"),
    Option("maps", nargs="*", metavar="MAP"),
    Option("sensor", choices=tuple(REGIMES)),
    Option("episodes"),
    Option("max_steps"),
    Option("coverage_goal"),
    Option("workers"),
    Option("backend", choices=BACKENDS),
    Option("ray_address", metavar="ADDRESS"),
)


def evaluation_config(args: argparse.Namespace) -> EvaluationConfig:
    """The :class:`EvaluationConfig` of the options given (the others at their defaults),
    checked: a bad option is refused naming its flag."""
    config = EvaluationConfig()
    apply_options(config, args, OPTIONS)
    checked(config.__post_init__, OPTIONS, "EvaluationConfig")
    return config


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

    config = evaluation_config(args)
    named = register_checkpoints(config.checkpoint)
    policies = config.policies or [p for p in DEFAULT_POLICIES if p in policy_names()]
    policies = list(policies) + [n for n in named if n not in policies]
    split = [] if config.split == "none" else scenes(config.split)
    if config.scenes is not None:
        split = split[: config.scenes]
    tasks = make_tasks(
        policies,
        split,
        config.maps,
        config.episodes,
        config.max_steps,
        config.sensor,
        coverage_goal=config.coverage_goal,
    )
    settings = run_settings(tasks)  # loads every checkpoint: a bad one fails before any work
    out = check_output_dir(args.out, "--out")  # after the inputs: a typo leaves no folder
    check_results_folder(out)
    check_folder_sensor(out, config.sensor)
    unknown = sorted(set(config.replace) - set(policies))
    if unknown:
        raise ValueError(f"--replace {unknown}: not among the policies evaluated now")
    check_settings(out, settings, ignore_policies=config.replace)
    with folder_lock(out, "evaluate"):
        if config.replace:
            dropped = drop_policies(out, config.replace)
            print(f"--replace: dropped {dropped} earlier episodes of {', '.join(config.replace)}")
        t0 = time.perf_counter()
        ran = run_tasks(
            tasks,
            out,
            workers=config.workers,
            settings=settings,
            backend=config.backend,
            address=config.ray_address,
        )
        wall = time.perf_counter() - t0
        files = write_report(out)
        if not args.no_gifs:
            files += write_gifs(tasks, out, policies)
        write_run_record(args, config, out, policies, split, tasks, ran, wall)
    print(f"{ran} episodes run ({len(tasks) - ran} already done) in {wall:.0f} s")
    print((out / "by_category.md").read_text())
    print((out / "planning_time.md").read_text())
    for f in files:
        print(f"wrote {f}")
    return 0


def write_run_record(
    args, config: EvaluationConfig, out: Path, policies, split, tasks, ran: int, wall: float
) -> None:
    """``out/run.json``: this command and what it ran, after the earlier runs' records."""
    meta = {
        "command": command_line(args),
        "policies": list(policies),
        "split": config.split,
        "scenes": len(split),
        "maps": [str(m) for m in config.maps],
        "sensor": config.sensor,
        "episodes_per_scene": config.episodes,
        "coverage_goal": config.coverage_goal,
        "start_poses": "episode 0: the plan's start; 1 .. N-1: seeded random (start_pose)",
        "tasks": len(tasks),
        "ran_now": ran,
        "wall_s_this_run": round(wall, 1),
        "workers": config.workers,
    }
    meta["runs"] = previous_runs(out) + [dict(meta)]
    atomic_write_text(out / "run.json", json.dumps(meta, indent=2) + "\n")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="every policy on every scene of a split: tables, curves")
    add_options(p, EvaluationConfig(), OPTIONS, record_defaults=True)
    p.add_argument("--out", default="out/evaluation")
    p.add_argument("--no-gifs", action="store_true", help="skip the GIF per policy")
    p.set_defaults(func=evaluate)
