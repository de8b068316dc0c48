"""The settings of a learned comparator's training run (:class:`ComparatorTrainConfig`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

from ..exploration.config import DEFAULT_SENSOR, check_sensor
from .checks import check_bool, check_int, check_real
from .ppo import PPOConfig
from .train_config import CRITIC_INPUTS

#: What the learned comparators' PPO settings share (one environment, constant learning rates
#: and clip, gamma 0.99, 4 epochs of 4 minibatches, clip 0.2 on the ratio and the value,
#: gradient norm 0.5); each paper's ``default_ppo`` sets the rest with :func:`comparator_ppo`.
COMPARATOR_PPO = PPOConfig(
    num_envs=1,
    anneal_lr=False,
    gamma=0.99,
    num_minibatches=4,
    update_epochs=4,
    clip_coef=0.2,
    anneal_clip=False,
    clip_vloss=True,
    max_grad_norm=0.5,
)


def comparator_ppo(**settings) -> PPOConfig:
    """:data:`COMPARATOR_PPO` with ``settings`` (fields of :class:`~.ppo.PPOConfig`) over it."""
    return replace(COMPARATOR_PPO, **settings)


@dataclass
class ComparatorTrainConfig:
    """Settings of a comparator's training run (every field checked; a bad one raises ValueError
    naming it)."""

    episodes: int
    """training episodes in total"""
    seed: int = 0
    """seeds the initial weights, scenes, resets, action sampling and minibatch shuffles"""
    workers: int = 1
    """processes running the episodes of an update (the result does not depend on it)"""
    episodes_per_update: int = 4
    """whole episodes per PPO update"""
    max_local_steps: int = 1000
    """local-step cap of a training episode (40 decisions of K = 25)"""
    curriculum_fraction: float = 0.3
    """first fraction of the episodes drawn from small and middle scenes only"""
    random_start: bool = True
    """random start pose in training episodes"""
    sensor: str = DEFAULT_SENSOR
    """the exploration regime (:data:`~cso_tutorial.exploration.env.REGIMES`; the comparison
    regime, that of the shipped CSO checkpoint, is ``"depth"``)"""
    path_cost_per_m: float = 0.01
    """reward subtracted per metre driven (the env's ``"area"`` reward; ANS: 0)"""
    reward_scale: float = 1.0
    """multiplies the env's reward before PPO sees it"""
    gamma_per_local_step: float | None = 0.998
    """semi-MDP discount per local step (a decision of k local steps: this ** k, as CSO's runs);
    None: the constant ``ppo.gamma`` per decision (as the papers)"""
    critic_input: str = "privileged"
    """the critic's map: ``"privileged"`` (its ``explorable`` channel is the ground truth, as
    NeuralCoMapping's critic and CSO's) or ``"observed"`` (that channel zeroed)"""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyperparameters"""

    def __post_init__(self) -> None:

        check_int("episodes", self.episodes, 1)
        check_int("seed", self.seed, 0)
        check_int("workers", self.workers, 1)
        check_int("episodes_per_update", self.episodes_per_update, 1)
        check_int("max_local_steps", self.max_local_steps, 1)
        check_real("curriculum_fraction", self.curriculum_fraction, 0.0, 1.0)
        check_bool("random_start", self.random_start)
        check_sensor(self.sensor)
        check_real("path_cost_per_m", self.path_cost_per_m, 0.0, math.inf)
        check_real("reward_scale", self.reward_scale, 0.0, math.inf, low_open=True)
        if self.gamma_per_local_step is not None:
            check_real("gamma_per_local_step", self.gamma_per_local_step, 0.0, 1.0, True)
        if self.critic_input not in CRITIC_INPUTS:
            raise ValueError(
                f"critic_input must be one of {', '.join(CRITIC_INPUTS)}, got {self.critic_input!r}"
            )
        if not isinstance(self.ppo, PPOConfig):
            raise ValueError(f"ppo must be a PPOConfig, got {type(self.ppo).__name__}")

    @property
    def num_updates(self) -> int:
        return -(-self.episodes // self.episodes_per_update)

    def to_dict(self) -> dict:
        return asdict(self)
