"""``train-comparator``: train a learned comparator of the CSO paper (:mod:`~..cso.comparators`).

``python -m cso_tutorial train-comparator {neural-comapping,ans,ariadne}`` calls
:func:`~cso_tutorial.cso.neural_comapping.train_neural_comapping`,
:func:`~cso_tutorial.cso.ans.train_ans` or :func:`~cso_tutorial.cso.ariadne.train_ariadne` with
that policy's own defaults (network sizes, PPO settings, reward and discount); a flag replaces
only its one setting (``--learning-rate``: ``ppo.learning_rate`` of the policy's default PPO).
Every flag and ``--out`` are checked before any training, and the run's card (``README.md``) and
``config.json`` record the canonical command line (:func:`~.provenance.command_line`). The
default ``--out`` is the folder the policy loads by default, ``data/checkpoints/<name>``.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import math
from pathlib import Path

from ..evaluation import catalog
from ..exploration.config import DEFAULT_SENSOR, REGIMES, check_sensor
from ..files import check_output_dir, folder_lock
from .provenance import canonical_argv, command_line

#: name -> module of the learned comparators (the one policy table's); each module declares its
#: training, ``TRAINING`` (its ``train_<name>`` function, ``default_ppo`` and ``kind``).
COMPARATORS: dict[str, str] = dict(catalog.COMPARATORS)
#: Training episodes when ``--episodes`` is not given (the comparators' TRAIN_HINT runs).
DEFAULT_EPISODES = 400
#: Files whose presence means ``--out`` already holds a run (as ``train_comparator`` checks).
RUN_FILES = ("config.json", "train_log.csv", "episodes.csv")


def default_out(name: str) -> str:
    """The folder ``make_policy(name)`` loads by default, relative to the checkout."""
    return f"data/checkpoints/{name}"


def _check_int(flag: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{flag} must be an integer >= {low}, got {value!r}")
    return value


def check_args(args: argparse.Namespace) -> None:
    """Every flag of ``args``, before any work; a bad one raises a ValueError naming it."""
    if args.name not in COMPARATORS:
        raise ValueError(f"comparator must be one of {', '.join(COMPARATORS)}, got {args.name!r}")
    _check_int("--episodes", args.episodes, 1)
    _check_int("--seed", args.seed, 0)
    _check_int("--workers", args.workers, 1)
    _check_int("--episodes-per-update", args.episodes_per_update, 1)
    _check_int("--max-local-steps", args.max_local_steps, 1)
    check_sensor(args.sensor, "--sensor")
    lr = args.learning_rate
    if lr is not None and not (isinstance(lr, int | float) and math.isfinite(lr) and lr > 0):
        raise ValueError(f"--learning-rate must be a finite number > 0, got {lr!r}")


def recorded_command(args: argparse.Namespace) -> str:
    """The canonical command line of ``args`` (:func:`~.provenance.command_line`) with the
    comparator's name, a positional argument the canonical form does not spell out."""
    if getattr(args, "subparser", None) is None:
        return command_line(args)
    words = canonical_argv(args)
    return command_line([words[0], args.name, *words[1:]])


def train_comparator_command(args: argparse.Namespace) -> int:
    check_args(args)
    module = importlib.import_module(COMPARATORS[args.name])
    train = getattr(module, module.TRAINING.function)
    ppo = module.TRAINING.default_ppo()
    if args.learning_rate is not None:
        ppo = dataclasses.replace(ppo, learning_rate=float(args.learning_rate))
    # Record the learning rate that is used, so the command line says it whatever the default.
    args.learning_rate = ppo.learning_rate
    if args.out is None:
        args.out = default_out(args.name)
    out = Path(args.out)
    held = [name for name in RUN_FILES if (out / name).exists()]
    if held:
        raise ValueError(
            f"--out: {out} already holds a run ({', '.join(held)}); use another folder"
        )
    check_output_dir(out, "--out")
    command = args.command or recorded_command(args)
    with folder_lock(out, "train-comparator"):  # a second run into the folder is refused
        result = train(
            args.episodes,
            args.seed,
            out,
            args.workers,
            episodes_per_update=args.episodes_per_update,
            max_local_steps=args.max_local_steps,
            sensor=args.sensor,
            ppo=ppo,
            progress=not args.no_progress,
            command=command,
        )
    print(f"wrote {result} ({args.name}, {args.episodes} episodes, seed {args.seed})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train-comparator",
        help="train a learned comparator of the CSO paper (NeuralCoMapping, ANS, ARiADNE) with PPO",
    )
    p.add_argument("name", choices=tuple(COMPARATORS), help="the comparator to train")
    p.add_argument(
        "--episodes",
        type=int,
        default=DEFAULT_EPISODES,
        help=f"training episodes (default {DEFAULT_EPISODES})",
    )
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="worker processes for the episodes (default 1; the result does not depend on it)",
    )
    p.add_argument(
        "--learning-rate",
        type=float,
        help="PPO actor learning rate (default: the comparator's own, e.g. 5e-4 "
        "NeuralCoMapping, 1e-4 ARiADNE)",
    )
    p.add_argument(
        "--sensor",
        choices=tuple(REGIMES),
        default=DEFAULT_SENSOR,
        help=f"exploration regime (default {DEFAULT_SENSOR}, the comparison's)",
    )
    p.add_argument(
        "--episodes-per-update", type=int, default=4, help="episodes per PPO update (default 4)"
    )
    p.add_argument(
        "--max-local-steps",
        type=int,
        default=1000,
        help="local-step cap of a training episode (default 1000)",
    )
    p.add_argument(
        "--out", help="output folder (default data/checkpoints/<name>, which the policy loads)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--command", help=argparse.SUPPRESS)
    p.set_defaults(func=train_comparator_command)
