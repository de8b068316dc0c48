"""The PPO vs A2C study of the short-range paper with stable-baselines3, resumable and logged.

One *run* is (env, reward mode, configuration, seed). :func:`~.run_train.train_run` trains it
with SB3 on a ``DummyVecEnv`` (the envs are cheap, so one process steps them faster than
subprocesses would), writes the learning curve to ``curve.csv`` and checkpoints the model and its
counters (the callbacks of :mod:`~cso_tutorial.navigation.callbacks`) so that ``resume=True``
carries on where a killed run stopped, and finally evaluates the policy on fixed seeded episodes
(:func:`~.run_eval.evaluate_model`), both with its mean action (deterministic) and with sampled
actions as in training (torch seeded per episode). The configurations are those of
:mod:`~.algos`: PPO and A2C side by side, as a fair comparison needs, and SAC.

Curriculum (``curriculum=True``, the paper's phases of growing difficulty, section III.C.3): the
complex env starts with goals 1-3 m away, then 1-6 m after a third of the budget, then the full
1-10 m after two thirds (:class:`~cso_tutorial.navigation.callbacks.GoalCurriculum`). Runs made
before the goal distance was set through ``env_method`` kept 1-10 m goals throughout (see
:class:`~cso_tutorial.navigation.callbacks.GoalCurriculum`).

Options (:class:`~.run_spec.RunSpec` fields, ``study`` flags; all off by default, which is the
study as it was, bit for bit):

* ``layouts="procedural"`` (complex env): each training episode in a new layout of the
  training split of :mod:`~cso_tutorial.navigation.layouts` (a million layouts that cannot be
  memorised), the best-checkpoint validation on the validation split, the final evaluation on
  the test split (plus the fixed held-out pool, comparable with fixed-pool runs).
  ``episodes_per_layout`` amortises the ~20 ms a new layout costs.
* ``shaping_weight``, ``shaping_anneal_steps``: potential-based shaping with the geodesic
  distance on top of the sparse reward (Ng, Harada and Russell 1999, which keeps the optimal
  policies; :mod:`~cso_tutorial.navigation.shaping`), annealed to 0 over that many run steps.
* ``curriculum="success"``: the goal distance moves up a level at 90 % success over the last
  100 training episodes and down at 50 % (:class:`~cso_tutorial.navigation.callbacks.
  SuccessCurriculum`, levels of :data:`~.run_spec.CURRICULUM`) instead of by step count.
* ``prev_action``, ``goal_bearing="cos_sin"``, ``lidar="log"``
  (:mod:`~cso_tutorial.navigation.observations`),
  ``frame_stack`` (``VecFrameStack``) and ``normalize`` (``VecNormalize`` of the observations
  over the stack, statistics saved as JSON beside every model zip): every model zip gets the
  card of :func:`~cso_tutorial.navigation.policy.save_policy`, so
  :func:`~cso_tutorial.navigation.policy.load_policy` acts on the raw env's observations.
* ``bc_episodes``: a behaviour-cloning warm start before RL
  (:mod:`~cso_tutorial.navigation.warmstart`), from the gap follower or (``bc_expert=
  "geodesic"``) the privileged :class:`~cso_tutorial.navigation.baseline.GeodesicExpert`, with
  ``dagger_rounds`` rounds of DAgger (the student drives, the expert labels).

Model zips are loaded by :func:`load_model` (:mod:`~cso_tutorial.navigation.checkpoints`),
which never unpickles their contents: a crafted zip cannot run code.

The study's pieces, each in its own module (all importable from here):

* :mod:`~.algos`: the SB3 configurations (:data:`~.algos.CONFIGS`: PPO and A2C as in the
  paper, with SB3's defaults and tuned; :data:`~.algos.OFF_POLICY_CONFIGS`: SAC).
* :mod:`~.run_spec`: :class:`~.run_spec.RunSpec`, one run and its options, checked, and its
  ``spec.json`` read back (:func:`~.run_spec.read_run_spec`,
  :func:`~.run_spec.check_resume_spec`).
* :mod:`~.run_envs`: the run's envs; :mod:`~.run_model`: its SB3 model, saved, resumed and
  wrapped with its observation pipeline; :mod:`~.run_warmstart`: the behaviour-cloning warm
  start.
* :mod:`~.run_eval`: evaluation on the test seeds, validation and the choice of the checkpoint.
* :mod:`~.run_train`: :func:`~.run_train.train_run`, the training loop of one run.
* :mod:`~.sweep`: a study's runs on :class:`~cso_tutorial.parallel.Executor`, several at once
  with the same results (``study --parallel-runs``).
* :mod:`~.ship`: the best run's model shipped with its card (``nav-ship-model``).
"""

from __future__ import annotations

from .algos import ALGO_CONFIGS, CONFIGS, DEFAULT_CONFIGS, OFF_POLICY_CONFIGS
from .checkpoints import load_model
from .run_envs import base_envs, env_options, make_env, make_vec_env, vec_normalize
from .run_eval import (
    evaluate_all,
    evaluate_model,
    select_on_validation,
    validate_model,
    validation_part,
    write_episodes,
)
from .run_model import (
    REPLAY_FILE,
    build_model,
    resume_model,
    run_learning_rate,
    run_policy,
    save_checkpoint,
    save_run_policy,
)
from .run_spec import (
    BC_SEED0,
    COUNT_MINIMA,
    CURRICULA,
    CURRICULUM,
    ENVS,
    EVAL_SEED0,
    LAYOUTS,
    MAX_FRAME_STACK,
    MAX_N_ENVS,
    MAX_UPDATE_THREADS,
    RESUMABLE_CHANGES,
    REWARDS,
    SUCCESS_DOWN,
    SUCCESS_UP,
    SUCCESS_WINDOW,
    VALID_SEED0,
    RunSpec,
    check_resume_spec,
    read_run_spec,
)
from .run_train import STALE_FILES, train_run
from .run_warmstart import warm_start
from .ship import check_output_file, ship_best_model, spec_options
from .sweep import StudyJob, run_study_job, train_runs

#: The study's API, importable from here (each piece lives in the module named above).
__all__ = [
    "ALGO_CONFIGS",
    "BC_SEED0",
    "CONFIGS",
    "COUNT_MINIMA",
    "CURRICULA",
    "CURRICULUM",
    "DEFAULT_CONFIGS",
    "ENVS",
    "EVAL_SEED0",
    "LAYOUTS",
    "MAX_FRAME_STACK",
    "MAX_N_ENVS",
    "MAX_UPDATE_THREADS",
    "OFF_POLICY_CONFIGS",
    "REPLAY_FILE",
    "RESUMABLE_CHANGES",
    "REWARDS",
    "STALE_FILES",
    "SUCCESS_DOWN",
    "SUCCESS_UP",
    "SUCCESS_WINDOW",
    "VALID_SEED0",
    "RunSpec",
    "StudyJob",
    "base_envs",
    "build_model",
    "check_output_file",
    "check_resume_spec",
    "env_options",
    "evaluate_all",
    "evaluate_model",
    "load_model",
    "make_env",
    "make_vec_env",
    "read_run_spec",
    "resume_model",
    "run_learning_rate",
    "run_policy",
    "run_study_job",
    "save_checkpoint",
    "save_run_policy",
    "select_on_validation",
    "ship_best_model",
    "spec_options",
    "train_run",
    "train_runs",
    "validate_model",
    "validation_part",
    "vec_normalize",
    "warm_start",
    "write_episodes",
]
