"""``study`` (PPO vs A2C, the short-range paper), ``nav-baseline`` and ``nav-ship-model``.

``study``'s options beyond the paper (procedural layouts, potential-based shaping, the
success-rate curriculum, observation options, a behaviour-cloning warm start, SAC) are the
fields of :class:`~cso_tutorial.navigation.run_spec.RunSpec`; every one is off by default, stored
in the run's ``spec.json``, part of its folder name, and checked before any run starts.

Every flag of a :class:`~cso_tutorial.navigation.run_spec.RunSpec` field comes from
:data:`OPTIONS` (:mod:`.options`): its help is the field's docstring, its default the field's and
its check the spec's own; :func:`run_command` writes a run's command line from the same table.
The sweep's own flags (``--env``, ``--algos``, ``--seeds``, ``--out``, ``--resume``,
``--report-only``, ``--parallel-runs``, ``--backend``, ``--ray-address``, ``--progress``) are
written here. ``--parallel-runs N`` trains N runs at once on the course's executor
(:mod:`~cso_tutorial.navigation.sweep`), with the run files that one at a time would write.

Model zips read here (``study --resume`` checkpoints, the runs ``nav-ship-model --results`` picks
from) go through :func:`~cso_tutorial.navigation.checkpoints.load_model`, which never unpickles
their contents: a zip with a pickled entry it cannot rebuild is refused with a one-line error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

from ..files import atomic_savefig, atomic_write_text, check_output_dir, folder_lock
from ..navigation.guide import GUIDES
from ..navigation.observations import GOAL_BEARINGS, LIDAR_SCALES
from ..navigation.runfiles import RunFile
from ..navigation.study import (
    ALGO_CONFIGS,
    DEFAULT_CONFIGS,
    ENVS,
    LAYOUTS,
    REWARDS,
    RunSpec,
    check_output_file,
    check_resume_spec,
    read_run_spec,
    ship_best_model,
    train_runs,
)
from ..navigation.warmstart import EXPERTS
from ..parallel import BACKENDS, check_backend
from .options import Option, add_options
from .provenance import command_line, write_command_log

#: The ``study`` flags that set a :class:`RunSpec` field, in the order of its help (None: where
#: ``--seeds`` goes).
OPTIONS = (
    Option("timesteps"),
    None,  # --seeds
    Option("n_envs"),
    Option("env_workers"),
    Option("batched_env"),
    Option("update_threads"),
    Option("reward", choices=REWARDS),
    Option("curriculum", choices=("steps", "success"), const=True),
    Option("eval_episodes"),
    Option("log_every"),
    Option("checkpoint_every"),
    Option("select_every"),
    Option("layouts", choices=LAYOUTS),
    Option("episodes_per_layout"),
    Option("shaping_weight"),
    Option("shaping_anneal_steps"),
    Option("shaping_gamma"),
    Option("prev_action"),
    Option("goal_bearing", choices=GOAL_BEARINGS),
    Option("lidar", choices=LIDAR_SCALES),
    Option("guide", choices=GUIDES),
    Option("frame_stack"),
    Option("normalize"),
    Option("bc_episodes"),
    Option("bc_epochs"),
    Option("bc_expert", choices=EXPERTS),
    Option("dagger_rounds"),
)
FLAGS = tuple(o for o in OPTIONS if o is not None)
#: The defaults of the flags (a spec's ``env`` and ``config`` change none of them).
DEFAULTS = RunSpec(env="simple", config=DEFAULT_CONFIGS[0])
#: Fields :func:`run_command` writes even at their default; the others only when they differ.
ALWAYS_RECORDED = (
    "timesteps",
    "n_envs",
    "reward",
    "eval_episodes",
    "log_every",
    "checkpoint_every",
    "select_every",
)
#: Fields of how a run is computed (not of what), written last by :func:`run_command`.
RECORDED_LAST = ("env_workers", "batched_env", "update_threads")
#: The order of a recorded command line (None: ``--seeds``).
RECORDED = tuple(o for o in OPTIONS if o is None or o.path not in RECORDED_LAST) + tuple(
    o for o in FLAGS if o.path in RECORDED_LAST
)


def run_command(spec: dict, out: str | Path) -> str:
    """The ``study`` command line that trains the run of ``spec`` (a run's ``spec.json``) into
    ``out``, from :data:`RECORDED`: the fields of :data:`ALWAYS_RECORDED`, and the others that
    differ from their defaults (a run without options keeps the command line it had before they
    existed). ``--seeds k`` trains seeds 0..k-1, so seed ``s`` is reached with ``--seeds s+1``."""
    argv = ["study", "--env", spec["env"], "--algos", spec["config"]]
    for option in RECORDED:
        if option is None:
            argv += ["--seeds", spec["seed"] + 1]
            continue
        default = getattr(DEFAULTS, option.path)
        value = spec.get(option.path, default)
        if option.path in ALWAYS_RECORDED:
            argv += [option.name, value]
        elif value != default:
            argv += [option.name] if value is True else [option.name, value]
    return command_line([*map(str, argv), "--out", str(out)])


#: The fields of the ``study`` options that apply to the complex env only: left off (at their
#: defaults) in the simple runs of a call that trains both envs, refused in a call without the
#: complex env (where they would change nothing).
COMPLEX_ONLY_FIELDS = (
    "curriculum",
    "layouts",
    "episodes_per_layout",
    "lidar",
    "guide",
    "batched_env",
)
#: ``(args attribute, flag, value when off)`` of each of them.
COMPLEX_ONLY = tuple(
    (o.dest, o.name, getattr(DEFAULTS, o.path))
    for path in COMPLEX_ONLY_FIELDS
    for o in FLAGS
    if o.path == path
)


def check_study_args(args: argparse.Namespace) -> None:
    """Refuse a ``study`` call that would train nothing (``--seeds`` below 1) or ignore an
    option it was given (a complex-env option without ``--env complex``).

    Raises:
        ValueError: Naming the option.
    """
    if args.seeds < 1:
        raise ValueError(
            f"--seeds must be >= 1 (the number of seeds per configuration, 0..N-1), got "
            f"{args.seeds}"
        )
    check_parallel_options(args)
    if "complex" in args.env:
        return
    for attr, flag, off in COMPLEX_ONLY:
        if getattr(args, attr) != off:
            raise ValueError(
                f"{flag} applies to --env complex only; this call trains --env "
                f"{' '.join(args.env)}: add complex or leave {flag} out"
            )


def check_parallel_options(args: argparse.Namespace) -> None:
    """``--parallel-runs`` must be >= 1, ``--backend`` able to run here (``ray``: its optional
    extra installed), and ``--ray-address`` comes with ``--backend ray`` only.

    Raises:
        ValueError: Naming the option.
    """
    if args.parallel_runs < 1:
        raise ValueError(f"--parallel-runs must be an integer >= 1, got {args.parallel_runs}")
    check_backend(args.backend, option="--backend")
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")


def study_specs(args: argparse.Namespace) -> list[RunSpec]:
    """Every run of a ``study`` call, built (and so checked, :func:`check_study_args` first)
    before the first one trains. Options that apply to the complex env only are left off for
    the simple env."""
    check_study_args(args)
    fields = {o.path: getattr(args, o.dest) for o in FLAGS}
    simple = {path: getattr(DEFAULTS, path) for path in COMPLEX_ONLY_FIELDS}
    specs = []
    for env in args.env:
        options = fields if env == "complex" else fields | simple
        for config in args.algos:
            for seed in range(args.seeds):
                specs.append(RunSpec(env=env, config=config, seed=seed, **options))
    return specs


def study_command_entries(out: Path) -> list[tuple[str, float | None]]:
    """``(entry, wall time)`` of every run below ``out`` (``*/spec.json``): the command that
    trains it, after a comment with its name, and its training wall time (``eval.json``).

    Raises:
        ValueError: A ``spec.json`` or ``eval.json`` with a bad or missing field (named).
    """
    entries = []
    for spec_path in sorted(out.glob("*/spec.json")):
        spec = asdict(read_run_spec(spec_path))
        eval_path = spec_path.parent / "eval.json"
        wall = (
            RunFile.read(eval_path).number("train_wall_s", 0.0, default=None)
            if eval_path.is_file()
            else None
        )
        entries.append((f"# {spec_path.parent.name}\n" + run_command(spec, out), wall))
    return entries


def write_study_commands(out: Path) -> Path:
    """Regenerate ``out/commands.txt`` from the run folders (:func:`study_command_entries`)."""
    return write_command_log(out, study_command_entries(out))


def check_run_files(out: Path) -> None:
    """Read and check every run's ``spec.json``, ``eval.json`` and ``bc.json`` below ``out`` as
    the study report does (:func:`write_study_report`), writing nothing: a malformed one fails
    here, before anything is trained or written.

    Raises:
        ValueError: Naming the file and the field.
    """
    from ..evaluation.nav_protocol import protocol_rows
    from ..navigation.report import eval_table

    study_command_entries(out)
    eval_table(out)
    protocol_rows(out)


#: The gap follower's per-episode test-split results (``nav-baseline``), paired in the protocol.
BASELINE_EPISODES = Path("data/results/navigation/baseline_test_episodes.csv")


def guided_episodes_of(baseline: Path, guide: str = "map") -> Path:
    """The guided gap follower's episode file beside ``baseline`` (``nav-baseline`` writes
    ``<stem>_test_episodes.csv``, ``<stem>_mapguide_test_episodes.csv`` and, for
    ``guide="map_route"``, ``<stem>_mapguide-route_test_episodes.csv``)."""
    part = "_mapguide" + ("" if guide == "map" else "-route")
    return baseline.with_name(baseline.name.replace("_test_episodes", part + "_test_episodes"))


def write_study_report(out: Path, baseline: Path | None = None) -> list[Path]:
    """``results.md``, ``protocol.{csv,md}`` (:mod:`~cso_tutorial.evaluation.nav_protocol`: the
    configurations over seeds, paired against the gap follower's episodes ``baseline``, default
    :data:`BASELINE_EPISODES` when it exists, and against the guided follower's episodes beside
    it, :func:`guided_episodes_of`), ``curves_<env>.png`` and ``commands.txt``, all from the run
    folders, every one of which is checked first (:func:`check_run_files`)."""
    from ..evaluation.nav_protocol import write_protocol
    from ..navigation.report import eval_table, plot_curves

    check_run_files(out)
    files = [atomic_write_text(out / "results.md", eval_table(out))]
    baseline = BASELINE_EPISODES if baseline is None else Path(baseline)
    files += write_protocol(
        out, baseline, guided_episodes_of(baseline), guided_episodes_of(baseline, "map_route")
    )
    for env in ENVS:
        if any(out.glob(f"{env}_*/curve.csv")):
            fig = plot_curves(out, env)
            files.append(
                atomic_savefig(fig, out / f"curves_{env}.png", dpi=100, bbox_inches="tight")
            )
            _close(fig)
    files.append(write_study_commands(out))
    return files


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def study(args: argparse.Namespace) -> int:
    if args.report_only:
        if not str(args.out).strip():
            raise ValueError("--out: an empty path; give the study folder to report on")
        out = Path(args.out)
        if not out.is_dir():
            raise FileNotFoundError(f"--out: no study folder {out} to report on")
        files = write_study_report(out)
        print((out / "protocol.md").read_text())
        print("wrote " + ", ".join(str(f) for f in files))
        return 0
    specs = study_specs(args)  # a bad option fails here, before anything is written
    out = check_output_dir(args.out)
    check_run_files(out)  # the runs already there, which the report at the end reads
    if args.resume:
        for spec in specs:
            check_resume_spec(spec, out)
    t0 = time.perf_counter()
    with folder_lock(out, "study"):  # a second study into the folder is refused at once
        train_runs(
            specs,
            out,
            resume=args.resume,
            progress_bar=args.progress,
            workers=args.parallel_runs,
            backend=args.backend,
            address=args.ray_address,
        )
        wall = time.perf_counter() - t0
        files = write_study_report(out)
    print((out / "protocol.md").read_text())
    print(f"wrote {', '.join(str(f) for f in files)} ({wall:.0f} s)")
    return 0


def ship_model(args: argparse.Namespace) -> int:
    out = check_output_file(args.out)  # before the re-measuring episodes
    card = ship_best_model(args.results, out, reward=args.reward)
    print(
        f"{args.out}: {card['run']} ({card['timesteps']} steps), success "
        f"{card['success_rate_100']:.2f} on 100 seeded test episodes, "
        f"{card['success_rate_20']:.2f} on the first 20 (validation "
        f"{card['validation_success']:.2f}: what picked it)"
    )
    return 0


def baseline(args: argparse.Namespace) -> int:
    import gymnasium as gym

    from ..navigation import ENV_IDS
    from ..navigation.baseline import GapFollower
    from ..navigation.evaluate import evaluate, summarise
    from ..navigation.study import EVAL_SEED0, write_episodes

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    path = check_output_file(args.out)  # before the episodes
    last = EVAL_SEED0 + args.episodes - 1
    out: dict = {"policy": "GapFollower()", "seeds": f"{EVAL_SEED0}..{last}"}
    seeds = range(EVAL_SEED0, EVAL_SEED0 + args.episodes)
    for kind in args.env:
        variants = [({}, kind)]
        if kind == "complex":
            variants = [
                ({"layout_seed": 0}, kind),
                ({"layout_seed": 1000}, f"{kind}_heldout_layouts"),
                ({"layout_split": "test"}, f"{kind}_test_split"),
                ({"layout_split": "test", "guide": "map"}, f"{kind}_test_split_mapguide"),
                (
                    {"layout_split": "test", "guide": "map_route"},
                    f"{kind}_test_split_mapguide_route",
                ),
            ]
        for kwargs, key in variants:
            env = gym.make(ENV_IDS[kind], **kwargs)
            results = evaluate(env, GapFollower(), seeds)
            env.close()
            out[key] = summarise(results)
            # the protocol pairs the study's runs with these (guided_episodes_of names the others)
            plain = path.with_name(path.stem + "_test_episodes.csv")
            files = {
                f"{kind}_test_split": ("test_split_episodes", plain),
                f"{kind}_test_split_mapguide": (
                    "test_split_mapguide_episodes",
                    guided_episodes_of(plain),
                ),
                f"{kind}_test_split_mapguide_route": (
                    "test_split_mapguide_route_episodes",
                    guided_episodes_of(plain, "map_route"),
                ),
            }
            if key in files:
                name, episodes = files[key]
                write_episodes(episodes, results)
                out[name] = episodes.name
            s = out[key]
            print(
                f"{key:24s} success {s['success_rate']:.2f} collision {s['collision_rate']:.2f} "
                f"timeout {s['timeout_rate']:.2f} path/straight {s['path_ratio']:.2f}"
            )
    out["command"] = command_line(args)
    atomic_write_text(path, json.dumps(out, indent=1))
    print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    register_study(sub)
    p = sub.add_parser(
        "nav-baseline", help="evaluate the scripted GapFollower on the study's test episodes"
    )
    p.add_argument("--env", nargs="+", choices=ENVS, default=list(ENVS))
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--out", default="data/results/navigation/baseline.json")
    p.set_defaults(func=baseline)

    p = sub.add_parser(
        "nav-ship-model", help="copy the best complex-env PPO model of a study to data/ with a card"
    )
    p.add_argument("--results", default="data/results/navigation", help="study folder")
    p.add_argument("--out", default="data/navigation_ppo_complex.zip", help="destination zip")
    p.add_argument(
        "--reward",
        choices=("sparse", "shaped"),
        help="only runs with this reward (default: any); the run is picked on validation",
    )
    p.set_defaults(func=ship_model)


def register_study(sub: argparse._SubParsersAction) -> None:
    """The ``study`` parser: its own flags and the :class:`RunSpec` ones (:data:`OPTIONS`)."""
    p = sub.add_parser(
        "study", help="train and evaluate SB3 PPO vs A2C (and SAC) on the navigation envs"
    )
    p.add_argument(
        "--env",
        nargs="+",
        choices=ENVS,
        default=["simple"],
        help="environment(s): simple, complex (default: simple)",
    )
    p.add_argument(
        "--algos",
        nargs="+",
        choices=tuple(ALGO_CONFIGS),
        default=list(DEFAULT_CONFIGS),
        help="configurations (default: the paper's PPO and A2C ones, all but ppo_batched and sac)",
    )
    cut = OPTIONS.index(None)
    add_options(p, DEFAULTS, OPTIONS[:cut])
    p.add_argument("--seeds", type=int, default=1, help="seeds per configuration")
    add_options(p, DEFAULTS, OPTIONS[cut + 1 :])
    # every field a study run reads is in the parsed arguments, at its default when not given
    p.set_defaults(**{o.dest: getattr(DEFAULTS, o.path) for o in FLAGS})
    p.add_argument("--out", default="runs/study", help="folder of the runs (default runs/study)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue runs from their checkpoints (loaded without unpickling)",
    )
    p.add_argument(
        "--report-only",
        action="store_true",
        help="train nothing: regenerate results.md, curves and commands.txt from the run folders",
    )
    p.add_argument(
        "--parallel-runs",
        type=int,
        default=1,
        metavar="N",
        help="runs trained at once (>= 1): worker processes, or Ray actors with --backend ray; "
        "the run files do not depend on it (default 1: one after another in this process)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="process",
        help="where the parallel runs train, with the same results: process (default; a pool "
        "on this machine) or ray (the optional extra cso_tutorial[ray])",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        help="with --backend ray: the cluster to run on (auto, or HOST:PORT of `ray start "
        "--head`); default a local Ray instance",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=sys.stdout.isatty(),
        help="SB3 progress bar (default: on a terminal)",
    )
    p.set_defaults(func=study)
