"""What the two learned comparators of the CSO paper share: training runs, checkpoints, cards.

The CSO paper compares its policy with two learned global policies, rebuilt in
:mod:`~.neural_comapping` (NeuralCoMapping, Ye et al., CVPR 2022) and :mod:`~.ans` (Active Neural
SLAM's global policy, Chaplot et al., ICLR 2020). Both are trained here the same way as the CSO
policy's PPO runs (:mod:`~.train`), so that the comparison differs only in the policy:

- episode ``k`` explores the training scene :func:`~.train.scene_for_episode` (seed and index
  alone pick it; a curriculum of small and middle scenes first), from a random start, in the
  decision-level model (:class:`~cso_tutorial.exploration.decision_model.ModelRolloutEnv`: the
  pymunk env starts each episode, every later decision runs without physics), with the critic's
  map channels on and the env's ``"area"`` reward (``path_cost_per_m`` per metre driven is
  subtracted; ANS's reward has no path term, so it passes 0);
- ``episodes_per_update`` whole episodes feed one :func:`~.ppo.ppo_update`; the episodes may run
  in ``workers`` processes and give the same transitions for any number of them (each episode's
  scene, reset seed and sampling generator depend only on the run's seed and its index);
- the run ends with the final weights saved in ``out`` (:func:`~.checkpoint.save_checkpoint`'s
  format plus a ``"kind"`` field, so a checkpoint of one policy is never loaded as another's),
  ``train_log.csv`` (one row per update), ``episodes.csv`` (one row per episode) and a card,
  ``README.md``, with the exact command that made it. There is no validation and no resume: these
  are comparators, trained once with their papers' PPO settings.

Checkpoints are read back with ``torch.load(..., weights_only=True)`` (no pickled code runs) by
:func:`load_comparator`, which checks the kind, the weights' SHA-256 against ``config.json``, and
that the weights fit the stored architecture and are finite.

This module gathers the public names the comparators share; the code lives in one module per
idea:

* :mod:`~.checks`: :func:`check_int`, :func:`check_real`, :func:`check_bool`,
  :func:`check_seed`.
* :mod:`~.checkpoint_policy`: :class:`CheckpointPolicy`, the loaded policy.
* :mod:`~.comparator_config`: :class:`ComparatorTrainConfig`.
* :mod:`~.comparator_episodes`: the training env and episodes (:func:`collect_episodes`,
  ``AdapterFn``).
* :mod:`~.comparator_checkpoint`: :func:`save_comparator`, :func:`load_comparator`.
* :mod:`~.comparator_card`: :func:`python_command`, :class:`Card`, :func:`write_card`.
* :mod:`~.comparator_run`: :func:`train_comparator` and its logs.
* :mod:`~.comparator_training`: :class:`ComparatorTraining`, what each ``train_<name>``
  declares.
"""

from .checkpoint_policy import CheckpointPolicy
from .checks import check_bool, check_int, check_real, check_seed
from .comparator_card import CARD, Card, python_command, write_card
from .comparator_checkpoint import load_comparator, save_comparator
from .comparator_config import ComparatorTrainConfig
from .comparator_episodes import (
    AdapterFn,
    collect_episodes,
    env_config,
    episode_setup,
    make_rollout_env,
    rollout_env,
    training_episode,
)
from .comparator_run import (
    EPISODE_COLUMNS,
    EPISODES_LOG,
    TRAIN_COLUMNS,
    TRAIN_LOG,
    train_comparator,
)
from .comparator_training import RECORDED_SETTINGS, ComparatorTraining

__all__ = [
    "CARD",
    "EPISODES_LOG",
    "EPISODE_COLUMNS",
    "RECORDED_SETTINGS",
    "TRAIN_COLUMNS",
    "TRAIN_LOG",
    "AdapterFn",
    "Card",
    "CheckpointPolicy",
    "ComparatorTrainConfig",
    "ComparatorTraining",
    "check_bool",
    "check_int",
    "check_real",
    "check_seed",
    "collect_episodes",
    "env_config",
    "episode_setup",
    "load_comparator",
    "make_rollout_env",
    "python_command",
    "rollout_env",
    "save_comparator",
    "train_comparator",
    "training_episode",
    "write_card",
]
