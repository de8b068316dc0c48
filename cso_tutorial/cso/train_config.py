"""The settings of a ``train-cso`` run: :class:`TrainConfig` and the defaults of its parts."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from ..exploration.config import DEFAULT_SENSOR, LEGACY_SENSOR, check_sensor
from .agents import CsoAgentConfig
from .critic import CriticConfig
from .ppo import (
    PPOConfig,
)

#: Size categories of the curriculum's first phase.
EARLY_CATEGORIES = ("small", "middle")


def default_ppo() -> PPOConfig:
    """PPO settings for CSO: NeuralCoMapping's clip 0.2, gamma 0.99 and GAE 0.95; a larger
    learning rate (1e-3, annealed), 10 epochs (stopped early at approx_kl 0.03) and the critic at
    the actor's rate, because a CPU run has about a hundred updates, not NeuralCoMapping's
    thousands (at lr 3e-4 and 4 epochs approx_kl stayed near 1e-4: the policy barely moved).
    Minibatches group graphs of similar size (``bucket_minibatches``: less padding, a quarter
    less update time)."""
    return PPOConfig(
        learning_rate=1e-3,
        critic_lr_scale=1.0,
        anneal_lr=True,
        gamma=0.99,
        gae_lambda=0.95,
        num_minibatches=4,
        update_epochs=10,
        clip_coef=0.2,
        anneal_clip=False,
        ent_coef=0.005,
        vf_coef=0.5,
        max_grad_norm=0.5,
        clip_grad_per_network=True,
        num_envs=1,
        target_kl=0.03,
        bucket_minibatches=True,
    )


def default_agent() -> CsoAgentConfig:
    """The trained agent: the CSO paper's GNN actor; NeuralCoMapping's critic layout at CPU size:
    channel widths 8, 16, 16, 16, 4 (against 64, 128, 128, 64, 16) and linear layers 128, 64
    (against 512, 256), 0.15 M parameters against 10 M, a forward and backward pass 2.3x cheaper
    than at a quarter width (``benchmarks/bench_train_throughput.py``). Checkpoints store their
    own sizes, so older ones (a quarter width, 512 and 256) still load."""
    return CsoAgentConfig(critic=CriticConfig(widths=(8, 16, 16, 16, 4), hidden=(128, 64)))


#: What PPO's validation may score (``TrainConfig.val_metric``).
VAL_METRICS = ("auc", "steps_to_95")
#: What the critic's map may show (``TrainConfig.critic_input``).
CRITIC_INPUTS = ("privileged", "observed")
#: Index of the ground-truth ``explorable`` channel in the critic's map.
EXPLORABLE_CHANNEL = 5
#: Where training episodes may run (``TrainConfig.rollouts``).
ROLLOUTS = ("env", "model")
#: The integer settings of :class:`TrainConfig` and their least values.
COUNTS = {
    "seed": 0,
    "episodes": 0,
    "episodes_per_update": 1,
    "max_local_steps": 1,
    "bc_episodes": 1,
    "bc_epochs": 1,
    "search_generations": 0,
    "search_population": 1,
    "search_episodes": 1,
    "dagger_rounds": 0,
    "dagger_episodes": 1,
    "dagger_epochs": 1,
    "workers": 1,
    "update_threads": 1,
    "checkpoint_every": 1,
    "val_every": 0,
    "val_scenes": 1,
    "dagger_val_scenes": 1,
    "val_max_local_steps": 1,
}


@dataclass
class TrainConfig:
    """Settings of a ``train-cso`` run."""

    episodes: int = 400
    """training episodes in total"""
    seed: int = 0
    """seeds scenes, resets, action sampling and minibatch shuffles"""
    episodes_per_update: int = 4
    """whole episodes collected per PPO update"""
    max_local_steps: int = 1000
    """local-step cap of a training episode (the env's max_steps; 40 global steps of K=25)"""
    curriculum_fraction: float = 0.3
    """first fraction of the episodes drawn from small and middle scenes only"""
    random_start: bool = True
    """random start pose in training episodes (validation uses each plan's start)"""
    reward_scale: float = 1.0
    """multiplies the env's reward before PPO sees it"""
    gamma_per_local_step: float | None = 0.998
    """semi-MDP discount per local step (a decision of k local steps: this ** k); None: the
    constant ppo.gamma per decision"""
    bc_policy: str | None = None
    """teacher policy name for a behaviour-cloning warm start of the actor (None: no warm start)"""
    bc_episodes: int = 40
    """teacher episodes on training scenes for the warm start"""
    bc_epochs: int = 20
    """epochs of behaviour cloning over those decisions"""
    search_generations: int = 0
    """generations of the cross-entropy search of the ``greedy-mix`` weights before DAgger and
    PPO (:mod:`~.search`; 0: none)"""
    search_population: int = 8
    """weight pairs scored per generation"""
    search_episodes: int = 8
    """training episodes (decision model) each pair is scored on, per generation"""
    search_std: float = 1.0
    """starting spread of the search around the prior's weights"""
    dagger_rounds: int = 0
    """rounds of DAgger before PPO (:mod:`~.dagger`; 0: none): the learner drives, the expert
    labels, the actor is fitted to every label so far"""
    dagger_expert: str = "oracle"
    """the registered policy that labels the DAgger states (default the privileged oracle)"""
    dagger_episodes: int = 16
    """training episodes labelled per DAgger round"""
    dagger_beta: float = 0.0
    """per-decision probability that the expert's choice is driven instead of the learner's"""
    dagger_epochs: int = 10
    """behaviour-cloning epochs over the aggregated labels after each round"""
    dagger_val_scenes: int = 12
    """validation scenes of the DAgger stage (the first of each category in turn)"""
    workers: int = 1
    """worker processes of the DAgger stage (labels and validation) and of the PPO episodes
    (each seeded by its index alone: the result does not depend on it)"""
    update_threads: int = 1
    """torch threads of the PPO update (the rollout workers are idle meanwhile, so 2 uses both
    cores; a float sum in another order may differ in its last bits from a 1-thread run)"""
    augment: bool = False
    """train each PPO episode on its scene under one of the square's 8 symmetries (rotation and
    flip augmentation, :meth:`~cso_tutorial.world.FloorPlan.transformed`), drawn from the seed and
    the episode index"""
    critic_input: str = "privileged"
    """what the critic's map shows: ``"privileged"`` (its ``explorable`` channel is the ground
    truth's reachable free space, as NeuralCoMapping's critic reads the explorable map; the
    critic only trains, so it may) or ``"observed"`` (that channel zeroed: only what the robot
    has seen)"""
    checkpoint_every: int = 5
    """updates between ``latest/`` checkpoints"""
    val_every: int = 10
    """updates between validation runs (0: never)"""
    val_scenes: int = 4
    """validation scenes used (the first of each category in turn: small, middle, large...)"""
    val_max_local_steps: int = 600
    """local-step budget of a validation episode (``val_metric = "auc"``)"""
    val_metric: str = "auc"
    """what PPO's validation keeps the best weights by: ``"auc"`` (mean coverage over
    ``val_max_local_steps``, :func:`evaluate_policy`) or ``"steps_to_95"`` (mean steps to 95 %
    with the env's own budget, :func:`~.dagger.validate_steps`: the metric of the comparison,
    slower)"""
    rollouts: str = "env"
    """where training episodes run: ``"env"`` (the pymunk env) or ``"model"`` (a decision-level
    model of it, :class:`~cso_tutorial.exploration.decision_model.ModelRolloutEnv`: no physics;
    validation always runs in the pymunk env)"""
    reward: str = "area"
    """the env's reward in training episodes, one of :data:`~cso_tutorial.exploration.env.REWARDS`
    (``"area"``: explored area minus path; ``"time"``: -1 per K local steps until the end)"""
    sensor: str = DEFAULT_SENSOR
    """the exploration regime of training and validation episodes, a key of
    :data:`~cso_tutorial.exploration.env.REGIMES` (a stored config without it was trained with
    the lidar, :data:`~cso_tutorial.exploration.config.LEGACY_SENSOR`)"""
    ppo: PPOConfig = field(default_factory=default_ppo)
    """PPO hyperparameters"""
    agent: CsoAgentConfig = field(default_factory=default_agent)
    """network sizes"""

    def __post_init__(self) -> None:
        from ..exploration.env import REWARDS

        check_sensor(self.sensor, "TrainConfig.sensor")

        for name, allowed in (
            ("val_metric", VAL_METRICS),
            ("rollouts", ROLLOUTS),
            ("reward", REWARDS),
            ("critic_input", CRITIC_INPUTS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"TrainConfig.{name} must be one of {', '.join(allowed)}, "
                    f"got {getattr(self, name)!r}"
                )
        for name, low in COUNTS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"TrainConfig.{name} must be an integer >= {low}, got {value!r}")
        if self.episodes < 1 and not (self.dagger_rounds or self.search_generations):
            raise ValueError(
                f"TrainConfig.episodes must be an integer >= 1 (0 only with a DAgger or search "
                f"stage), got {self.episodes}"
            )
        for name in ("val_scenes", "dagger_val_scenes"):
            if not 1 <= getattr(self, name) <= 29:
                raise ValueError(
                    f"TrainConfig.{name} must be between 1 and 29 (the validation split), "
                    f"got {getattr(self, name)}"
                )
        self._check_reals()
        from ..exploration.policies import check_policy_name

        check_policy_name(self.dagger_expert)
        if self.search_generations and self.agent.actor.prior != "greedy-mix":
            raise ValueError(
                "TrainConfig.search_generations needs the greedy-mix prior (agent.actor.prior), "
                f"got prior {self.agent.actor.prior!r}"
            )
        if self.search_population < 4:
            raise ValueError(
                f"TrainConfig.search_population must be >= 4, got {self.search_population}"
            )
        if not 0.0 <= self.dagger_beta <= 1.0:
            raise ValueError(f"TrainConfig.dagger_beta must be in [0, 1], got {self.dagger_beta!r}")

    def _check_reals(self) -> None:
        """The real-valued settings, PPO's included (each in its range, finite)."""
        ppo = self.ppo
        for name, value, low, high, open_low in (
            ("curriculum_fraction", self.curriculum_fraction, 0.0, 1.0, False),
            ("reward_scale", self.reward_scale, 0.0, math.inf, True),
            ("search_std", self.search_std, 0.0, math.inf, True),
            ("ppo.learning_rate", ppo.learning_rate, 0.0, math.inf, True),
            ("ppo.prior_lr_scale", ppo.prior_lr_scale, 0.0, math.inf, True),
            ("ppo.kl_ref_coef", ppo.kl_ref_coef, 0.0, math.inf, False),
        ):
            inside = value > low if open_low else value >= low
            if not (math.isfinite(value) and inside and value <= high):
                bracket = "(" if open_low else "["
                raise ValueError(
                    f"TrainConfig.{name} must be a finite number in {bracket}{low:g}, {high:g}], "
                    f"got {value!r}"
                )
        if ppo.update_epochs < 1:
            raise ValueError(f"TrainConfig.ppo.update_epochs must be >= 1, got {ppo.update_epochs}")
        gamma = self.gamma_per_local_step
        if gamma is not None and not 0.0 < gamma <= 1.0:
            raise ValueError(f"TrainConfig.gamma_per_local_step must be in (0, 1], got {gamma!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["agent"] = self.agent.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict, where: str = "train config") -> TrainConfig:
        """Inverse of :meth:`to_dict`; a dict that is not one raises ValueError naming ``where``."""
        try:
            d = {"sensor": LEGACY_SENSOR} | dict(d)  # stored before the depth regime existed
            d["ppo"] = PPOConfig(**d["ppo"])
            d["agent"] = CsoAgentConfig.from_dict(d["agent"])
            return cls(**d)
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{where}: not a train-cso config ({err})") from err

    @property
    def num_updates(self) -> int:
        return -(-self.episodes // self.episodes_per_update)
