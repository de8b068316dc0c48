"""``study`` (PPO vs A2C, the short-range paper), ``nav-baseline`` and ``nav-ship-model``.

``study``'s options beyond the paper (procedural layouts, potential-based shaping, the
success-rate curriculum, observation options, a behaviour-cloning warm start, SAC) are the
fields of :class:`~cso_tutorial.navigation.study.RunSpec`; every one is off by default, stored in
the run's ``spec.json``, part of its folder name, and checked before any run starts.

Model zips read here (``study --resume`` checkpoints, the runs ``nav-ship-model --results`` picks
from) go through :func:`~cso_tutorial.navigation.study.load_model`, which never unpickles their
contents: a zip with a pickled entry it cannot rebuild is refused with a one-line error.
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
    MAX_FRAME_STACK,
    SUCCESS_DOWN,
    SUCCESS_UP,
    SUCCESS_WINDOW,
    RunSpec,
    check_output_file,
    check_resume_spec,
    read_run_spec,
    ship_best_model,
    train_run,
)
from ..navigation.warmstart import EXPERTS
from .provenance import command_line, write_command_log


def run_command(spec: dict, out: str | Path) -> str:
    """The ``study`` command line that trains the run of ``spec`` (a run's ``spec.json``) into
    ``out``. ``--seeds k`` trains seeds 0..k-1, so seed ``s`` is reached with ``--seeds s+1``."""
    argv = ["study", "--env", spec["env"], "--algos", spec["config"]]
    argv += ["--timesteps", spec["timesteps"], "--seeds", spec["seed"] + 1]
    argv += ["--n-envs", spec["n_envs"], "--reward", spec["reward"]]
    cur = spec.get("curriculum")
    argv += [] if not cur else ["--curriculum"] if cur is True else ["--curriculum", cur]
    argv += ["--eval-episodes", spec["eval_episodes"], "--log-every", spec["log_every"]]
    argv += ["--checkpoint-every", spec["checkpoint_every"], "--select-every", spec["select_every"]]
    argv += _option_argv(spec)
    return command_line([*map(str, argv), "--out", str(out)])


#: ``(spec.json key, flag)`` of the options, written by :func:`run_command` when not default.
OPTION_FLAGS = (
    ("layouts", "--layouts"),
    ("episodes_per_layout", "--episodes-per-layout"),
    ("shaping_weight", "--shaping-weight"),
    ("shaping_anneal_steps", "--shaping-anneal-steps"),
    ("shaping_gamma", "--shaping-gamma"),
    ("prev_action", "--prev-action"),
    ("goal_bearing", "--goal-bearing"),
    ("lidar", "--lidar"),
    ("guide", "--guide"),
    ("frame_stack", "--frame-stack"),
    ("normalize", "--normalize"),
    ("bc_episodes", "--bc-episodes"),
    ("bc_epochs", "--bc-epochs"),
    ("bc_expert", "--bc-expert"),
    ("dagger_rounds", "--dagger-rounds"),
    ("env_workers", "--env-workers"),
    ("batched_env", "--batched-env"),
    ("update_threads", "--update-threads"),
)


def _option_argv(spec: dict) -> list:
    """The flags of the options of ``spec`` that differ from their defaults (a run without
    options keeps the command line it had before they existed)."""
    default = vars(RunSpec(env=spec["env"], config=spec["config"]))
    argv: list = []
    for key, flag in OPTION_FLAGS:
        value = spec.get(key, default[key])
        if value == default[key]:
            continue
        argv += [flag] if value is True else [flag, value]
    return argv


#: ``(args attribute, flag, value when off)`` of the ``study`` options that apply to the
#: complex env only: left off the simple runs of a call that trains both envs, refused in a call
#: without the complex env (where they would change nothing).
COMPLEX_ONLY = (
    ("curriculum", "--curriculum", False),
    ("layouts", "--layouts", "fixed"),
    ("episodes_per_layout", "--episodes-per-layout", 1),
    ("lidar", "--lidar", "linear"),
    ("guide", "--guide", "none"),
    ("batched_env", "--batched-env", False),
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
    if "complex" in args.env:
        return
    for attr, flag, off in COMPLEX_ONLY:
        if getattr(args, attr) != off:
            raise ValueError(
                f"{flag} applies to --env complex only; this call trains --env "
                f"{' '.join(args.env)}: add complex or leave {flag} out"
            )


def study_specs(args: argparse.Namespace) -> list[RunSpec]:
    """Every run of a ``study`` call, built (and so checked, :func:`check_study_args` first)
    before the first one trains. Options that apply to the complex env only are left off for
    the simple env."""
    check_study_args(args)
    specs = []
    for env in args.env:
        complex_only = env == "complex"
        for config in args.algos:
            for seed in range(args.seeds):
                specs.append(
                    RunSpec(
                        env=env,
                        config=config,
                        reward=args.reward,
                        seed=seed,
                        timesteps=args.timesteps,
                        n_envs=args.n_envs,
                        curriculum=args.curriculum if complex_only else False,
                        eval_episodes=args.eval_episodes,
                        log_every=args.log_every,
                        checkpoint_every=args.checkpoint_every,
                        select_every=args.select_every,
                        layouts=args.layouts if complex_only else "fixed",
                        episodes_per_layout=args.episodes_per_layout if complex_only else 1,
                        shaping_weight=args.shaping_weight,
                        shaping_anneal_steps=args.shaping_anneal_steps,
                        shaping_gamma=args.shaping_gamma,
                        prev_action=args.prev_action,
                        goal_bearing=args.goal_bearing,
                        lidar=args.lidar if complex_only else "linear",
                        guide=args.guide if complex_only else "none",
                        frame_stack=args.frame_stack,
                        normalize=args.normalize,
                        bc_episodes=args.bc_episodes,
                        bc_epochs=args.bc_epochs,
                        bc_expert=args.bc_expert,
                        dagger_rounds=args.dagger_rounds,
                        env_workers=args.env_workers,
                        batched_env=args.batched_env and complex_only,
                        update_threads=args.update_threads,
                    )
                )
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
        for spec in specs:
            train_run(spec, out, resume=args.resume, progress_bar=args.progress)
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
    p.add_argument("--timesteps", type=int, default=100_000, help="steps per run")
    p.add_argument("--seeds", type=int, default=1, help="seeds per configuration")
    p.add_argument(
        "--n-envs",
        type=int,
        default=2,
        help="training envs (8-16 raise the steps per second)",
    )
    p.add_argument(
        "--env-workers",
        type=int,
        default=1,
        help="processes that step the training envs, each a slice in sequence (1: all in the "
        "training process; the transitions do not depend on it)",
    )
    p.add_argument(
        "--batched-env",
        action="store_true",
        help="complex env: step the physics and lidar of all training envs of a process in one "
        "numpy pass (equal to pymunk's to rounding until a contact ends the episode)",
    )
    p.add_argument(
        "--update-threads",
        type=int,
        default=1,
        help="torch threads of the gradient updates (the rollouts use one; the env workers "
        "wait during updates, so 2 uses a two-core machine's second core)",
    )
    p.add_argument("--reward", choices=("sparse", "shaped"), default="sparse")
    p.add_argument(
        "--curriculum",
        nargs="?",
        const=True,
        default=False,
        choices=("steps", "success"),
        help="complex env: goals 1-3 m, then 1-6 m, then 1-10 m; alone (or 'steps'): after a "
        f"third and two thirds of the steps; 'success': one level up at a success rate of "
        f"{SUCCESS_UP:g} over the last {SUCCESS_WINDOW} training episodes, down at "
        f"{SUCCESS_DOWN:g}",
    )
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument("--log-every", type=int, default=5_000, help="steps per curve row")
    p.add_argument("--checkpoint-every", type=int, default=50_000)
    p.add_argument(
        "--select-every",
        type=int,
        default=0,
        help="steps between validations that keep best_model.zip (0: off)",
    )
    _add_option_arguments(p)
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
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=sys.stdout.isatty(),
        help="SB3 progress bar (default: on a terminal)",
    )
    p.set_defaults(func=study)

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


def _add_option_arguments(p: argparse.ArgumentParser) -> None:
    """The ``study`` flags of the :class:`RunSpec` options (all off by default)."""
    p.add_argument(
        "--layouts",
        choices=LAYOUTS,
        default="fixed",
        help="complex env: 'fixed' pool of 16 layouts, or 'procedural': a new layout of the "
        "training split every episode, validation and test splits for selection and evaluation",
    )
    p.add_argument(
        "--episodes-per-layout",
        type=int,
        default=1,
        help="procedural layouts: training episodes per layout (amortises ~20 ms per layout)",
    )
    p.add_argument(
        "--shaping-weight",
        type=float,
        default=0.0,
        help="potential-based shaping (geodesic distance, Ng et al. 1999) on the sparse reward",
    )
    p.add_argument(
        "--shaping-anneal-steps",
        type=int,
        default=None,
        help="run steps over which the shaping weight falls linearly to 0 (default: constant)",
    )
    p.add_argument(
        "--shaping-gamma",
        type=float,
        help="discount of the shaping term (default: the agent's, potential-based for the "
        "discounted task; 1: pure progress, no bonus for staying far from the goal)",
    )
    p.add_argument(
        "--prev-action", action="store_true", help="append the previous action to the observation"
    )
    p.add_argument(
        "--goal-bearing",
        choices=GOAL_BEARINGS,
        default="angle",
        help="goal bearing as the paper's theta/pi or as (cos, sin), continuous behind the robot",
    )
    p.add_argument(
        "--lidar",
        choices=LIDAR_SCALES,
        default="linear",
        help="complex env: lidar entries as the paper's range/10 or as ln(range), which "
        "spreads the near ranges that decide collisions",
    )
    p.add_argument(
        "--guide",
        choices=GUIDES,
        default="none",
        help="complex env: 'map' puts in the goal's place the waypoint that Fast Marching plans "
        "on the robot's own lidar map (unseen space free): a global planner for the local policy",
    )
    p.add_argument(
        "--frame-stack",
        type=int,
        default=1,
        help=f"observations stacked (VecFrameStack), 1-{MAX_FRAME_STACK} (1: none)",
    )
    p.add_argument(
        "--normalize",
        action="store_true",
        help="VecNormalize the observations (statistics saved as JSON beside each model)",
    )
    p.add_argument(
        "--bc-episodes",
        type=int,
        default=0,
        help="behaviour-cloning warm start: gap-follower episodes to fit the policy to (0: off)",
    )
    p.add_argument("--bc-epochs", type=int, default=10, help="epochs of the warm start's fit")
    p.add_argument(
        "--bc-expert",
        choices=EXPERTS,
        default="gap",
        help="the warm start's expert: the gap follower, or the privileged geodesic teacher "
        "(plans on the map; complex env)",
    )
    p.add_argument(
        "--dagger-rounds",
        type=int,
        default=0,
        help="DAgger rounds after the first fit: the student drives --bc-episodes episodes, "
        "the expert labels them, the student is refitted on all labels (0: off)",
    )
