"""``train-cso``: train the CSO global policy (:mod:`cso_tutorial.cso.train`).

Every flag but ``--out``, ``--resume`` and ``--no-progress`` sets one field of
:class:`~cso_tutorial.cso.train.TrainConfig` (:data:`OPTIONS`); its help is the field's
docstring and its check the config's own (:mod:`.options`). Flags not given keep their defaults
for a new run, and the stored run's values for ``--resume`` (which refuses a flag that changes
them, except a larger ``--episodes``: see :func:`~cso_tutorial.cso.train.resume_config`). The
flags and ``--out`` are checked before any training.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..cso.prior import PRIORS
from ..cso.recipes import RECIPES, SHIPPED, recipe_argv
from ..cso.train import CRITIC_INPUTS, ROLLOUTS, VAL_METRICS, TrainConfig, stored_config, train
from ..exploration.env import REGIMES, REWARDS
from ..files import check_output_dir, folder_lock
from .options import Option, add_options, apply_options, checked
from .provenance import command_line

#: The options of ``train-cso``, in the order of its help (and of a recorded command line).
OPTIONS = (
    Option("episodes"),
    Option("seed"),
    None,  # --out and --resume
    Option("episodes_per_update"),
    Option("max_local_steps"),
    Option("val_every"),
    Option("bc_policy"),
    Option("bc_episodes"),
    Option("ppo.learning_rate"),
    Option("sensor", choices=tuple(REGIMES)),
    Option("rollouts", choices=ROLLOUTS),
    Option("agent.actor.prior", choices=(*PRIORS, "none"), none=True),
    Option("reward", choices=REWARDS),
    Option("dagger_rounds"),
    Option("search_generations"),
    Option("search_population"),
    Option("search_episodes"),
    Option("dagger_episodes"),
    Option("dagger_expert"),
    Option("dagger_beta"),
    Option("workers"),
    Option("update_threads"),
    Option("augment"),
    Option("critic_input", choices=CRITIC_INPUTS),
    Option("ppo.kl_ref_coef", flag="--kl-ref"),
    Option("ppo.prior_lr_scale"),
    Option("ppo.update_epochs"),
    Option("val_scenes", also=("dagger_val_scenes",)),
    Option("val_metric", choices=VAL_METRICS),
    Option("curriculum_fraction"),
    Option("random_start"),
    Option("reward_scale"),
    Option("gamma_per_local_step", none=True),
    Option("bc_epochs"),
    Option("search_std"),
    Option("dagger_epochs"),
    Option("dagger_val_scenes"),
    Option("checkpoint_every"),
    Option("val_max_local_steps"),
)
FLAGS = tuple(o for o in OPTIONS if o is not None)


def train_cso(args: argparse.Namespace) -> int:
    if args.resume and not Path(args.out).exists():
        raise FileNotFoundError(f"--resume: nothing to resume, {args.out} does not exist")
    if args.recipe is not None:
        fill_from_recipe(args)
    config = (stored_config(args.out) if args.resume else None) or TrainConfig()
    apply_options(config, args, FLAGS)
    checked(config.__post_init__, FLAGS, "TrainConfig")  # every flag, before any work
    folder = check_output_dir(args.out, "--out")
    command = args.command or command_line(args)
    with folder_lock(folder, "train-cso"):  # a second run into the folder is refused at once
        out = train(
            config, args.out, resume=args.resume, progress=not args.no_progress, command=command
        )
    best = json.loads((out / "config.json").read_text())
    score = best.get("val_auc")
    if score is None:
        print(f"wrote {out} (update {best.get('update')})")
    elif best.get("val_metric") == "steps_to_95":
        print(f"wrote {out}: best validation steps to 95 % {-score:.1f} at update {best['update']}")
    else:
        print(f"wrote {out}: best validation coverage AUC {score:.3f} at update {best['update']}")
    return 0


def fill_from_recipe(args: argparse.Namespace) -> None:
    """Give ``args`` the options of its ``--recipe`` (:mod:`~cso_tutorial.cso.recipes`) that
    the command line did not: a flag given wins over the recipe."""
    parser = getattr(args, "subparser", None)
    if parser is None:  # called without cso_tutorial.cli: a parser of this command alone
        parser = register(argparse.ArgumentParser().add_subparsers())
    recipe = parser.parse_args(recipe_argv(args.recipe))
    for option in FLAGS:
        if not hasattr(args, option.dest) and hasattr(recipe, option.dest):
            setattr(args, option.dest, getattr(recipe, option.dest))


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("train-cso", help="train the CSO global policy with PPO on generated scenes")
    cut = OPTIONS.index(None)
    add_options(p, TrainConfig(), OPTIONS[:cut])
    p.add_argument("--out", default="runs/cso", help="output folder (default runs/cso)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in OUT from OUT/latest, with its stored settings "
        "(--episodes may grow them)",
    )
    add_options(p, TrainConfig(), OPTIONS[cut + 1 :])
    p.add_argument(
        "--recipe",
        metavar="NAME",
        help="start from a named recipe (flags given here win): shipped (the recipe of "
        f"data/checkpoints/cso, {SHIPPED}) or one of the ablation's rows: {', '.join(RECIPES)}",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--command", help=argparse.SUPPRESS)
    p.set_defaults(func=train_cso)
    return p
