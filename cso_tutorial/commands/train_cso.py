"""``train-cso``: train the CSO global policy (:mod:`cso_tutorial.cso.train`).

Flags not given keep their defaults for a new run, and the stored run's values for ``--resume``
(which refuses a flag that changes them, except a larger ``--episodes``: see
:func:`~cso_tutorial.cso.train.resume_config`). The flags and ``--out`` are checked before any
training.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..cso.prior import PRIORS
from ..cso.train import CRITIC_INPUTS, TrainConfig, stored_config, train
from ..exploration.env import REGIMES, REWARDS
from ..files import check_output_dir, folder_lock
from .provenance import command_line


def train_cso(args: argparse.Namespace) -> int:
    if args.resume and not Path(args.out).exists():
        raise FileNotFoundError(f"--resume: nothing to resume, {args.out} does not exist")
    config = (stored_config(args.out) if args.resume else None) or TrainConfig()
    if args.seed is not None:
        config.seed = args.seed
    if args.episodes is not None:
        config.episodes = args.episodes
    if args.episodes_per_update is not None:
        config.episodes_per_update = args.episodes_per_update
    if args.max_local_steps is not None:
        config.max_local_steps = args.max_local_steps
    if args.val_every is not None:
        if args.val_every < 0:
            raise ValueError(f"--val-every must be >= 0, got {args.val_every}")
        config.val_every = args.val_every
    if args.rollouts is not None:
        config.rollouts = args.rollouts
    if args.prior is not None:
        config.agent.actor.prior = None if args.prior == "none" else args.prior
    if args.reward is not None:
        config.reward = args.reward  # argparse checked it against REWARDS
    if args.sensor is not None:
        config.sensor = args.sensor  # argparse checked it against REGIMES
    if args.bc_policy is not None:
        config.bc_policy = args.bc_policy
    if args.bc_episodes is not None:
        config.bc_episodes = args.bc_episodes
    if args.augment:
        config.augment = True
    if args.critic_input is not None:
        config.critic_input = args.critic_input  # argparse checked it against CRITIC_INPUTS
    names = ("dagger_rounds", "dagger_episodes", "dagger_expert", "dagger_beta", "workers")
    names += ("update_threads",)
    names += ("search_generations", "search_population", "search_episodes")
    for name in names:
        if getattr(args, name) is not None:
            setattr(config, name, getattr(args, name))
    if args.dagger_expert is not None:
        from ..exploration.policies import check_policy_name

        check_policy_name(args.dagger_expert)
    config.__post_init__()  # checks the DAgger fields before any work
    if args.val_scenes is not None:
        if not 1 <= args.val_scenes <= 29:
            raise ValueError(f"--val-scenes must be between 1 and 29, got {args.val_scenes}")
        config.val_scenes = config.dagger_val_scenes = args.val_scenes
    if args.val_metric is not None:
        config.val_metric = args.val_metric
    if args.prior_lr_scale is not None:
        if not args.prior_lr_scale > 0:
            raise ValueError(f"--prior-lr-scale must be > 0, got {args.prior_lr_scale}")
        config.ppo.prior_lr_scale = args.prior_lr_scale
    if args.update_epochs is not None:
        if args.update_epochs < 1:
            raise ValueError(f"--update-epochs must be >= 1, got {args.update_epochs}")
        config.ppo.update_epochs = args.update_epochs
    if args.kl_ref is not None:
        if not args.kl_ref >= 0:
            raise ValueError(f"--kl-ref must be >= 0, got {args.kl_ref}")
        config.ppo.kl_ref_coef = args.kl_ref
    if args.learning_rate is not None:
        if not args.learning_rate > 0:
            raise ValueError(f"--learning-rate must be > 0, got {args.learning_rate}")
        config.ppo.learning_rate = args.learning_rate
    for name in ("episodes", "episodes_per_update", "max_local_steps"):
        if name == "episodes" and config.episodes == 0:
            if config.dagger_rounds or config.search_generations:
                continue  # imitation or search alone, no PPO
        if getattr(config, name) < 1:
            flag = "--" + name.replace("_", "-")
            raise ValueError(f"{flag} must be >= 1, got {getattr(config, name)}")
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


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train-cso", help="train the CSO global policy with PPO on generated scenes")
    p.add_argument("--episodes", type=int, help="training episodes in total (default 400)")
    p.add_argument("--seed", type=int, help="seed (default 0)")
    p.add_argument("--out", default="runs/cso", help="output folder (default runs/cso)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in OUT from OUT/latest, with its stored settings "
        "(--episodes may grow them)",
    )
    p.add_argument("--episodes-per-update", type=int, help="episodes per PPO update (default 4)")
    p.add_argument("--max-local-steps", type=int, help="local-step cap per episode (default 1000)")
    p.add_argument("--val-every", type=int, help="updates between validations (0: never)")
    p.add_argument(
        "--bc-policy",
        help="warm-start the actor by imitating this policy "
        "(e.g. greedy-info; default: none, random weights)",
    )
    p.add_argument("--bc-episodes", type=int, help="teacher episodes for --bc-policy (default 40)")
    p.add_argument("--learning-rate", type=float, help="PPO actor learning rate (default 1e-3)")
    p.add_argument(
        "--sensor",
        choices=tuple(REGIMES),
        help="exploration regime of the training and validation episodes (default lidar)",
    )
    p.add_argument(
        "--rollouts",
        choices=("env", "model"),
        help="where training episodes run: env (pymunk, default) or model (the decision-level "
        "model: no physics; validation stays in the env)",
    )
    p.add_argument(
        "--prior",
        choices=(*PRIORS, "none"),
        help="a base policy the actor's scores are a residual on (greedy-info: the untrained "
        "actor is exactly Greedy-Info; default none, the CSO paper's actor)",
    )
    p.add_argument(
        "--reward",
        choices=REWARDS,
        help="training reward (default area: explored m^2 minus path; time: -1 per K local "
        "steps until the episode ends)",
    )
    p.add_argument(
        "--dagger-rounds",
        type=int,
        help="DAgger rounds before PPO (default 0): the learner drives, the expert labels "
        "(with it, --episodes 0 trains no PPO)",
    )
    p.add_argument(
        "--search-generations",
        type=int,
        help="generations of the cross-entropy search of the greedy-mix weights before DAgger "
        "and PPO (default 0)",
    )
    p.add_argument("--search-population", type=int, help="weight pairs per generation (8)")
    p.add_argument(
        "--search-episodes", type=int, help="training episodes per pair and generation (8)"
    )
    p.add_argument("--dagger-episodes", type=int, help="episodes labelled per round (default 16)")
    p.add_argument("--dagger-expert", help="the policy that labels (default oracle)")
    p.add_argument(
        "--dagger-beta",
        type=float,
        help="probability per decision that the expert's choice is driven (default 0)",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="worker processes for the DAgger stage and the PPO episodes (default 1; the "
        "result does not depend on it)",
    )
    p.add_argument(
        "--update-threads",
        type=int,
        help="torch threads of each PPO update (default 1; 2 uses both cores while the "
        "workers wait)",
    )
    p.add_argument(
        "--augment",
        action="store_true",
        help="train each PPO episode on its scene rotated and flipped (one of 8 symmetries)",
    )
    p.add_argument(
        "--critic-input",
        choices=CRITIC_INPUTS,
        help="what the critic's map shows: privileged (default: the ground truth's explorable "
        "space, as NeuralCoMapping) or observed (only what the robot has seen)",
    )
    p.add_argument(
        "--kl-ref",
        type=float,
        help="PPO penalty weight on KL(pi || the policy PPO starts from) (default 0: none)",
    )
    p.add_argument(
        "--prior-lr-scale",
        type=float,
        help="PPO learning rate of the greedy-mix prior's two weights, as a multiple of the "
        "actor's (default 1)",
    )
    p.add_argument("--update-epochs", type=int, help="PPO epochs per update (default 10)")
    p.add_argument(
        "--val-scenes",
        type=int,
        help="validation scenes of PPO and of the DAgger stage (1 to 29; defaults 4 and 12)",
    )
    p.add_argument(
        "--val-metric",
        choices=("auc", "steps_to_95"),
        help="PPO keeps the weights best on validation by this (default auc; steps_to_95: "
        "mean steps to 95 %% with the env's budget, slower)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--command", help=argparse.SUPPRESS)
    p.set_defaults(func=train_cso)
