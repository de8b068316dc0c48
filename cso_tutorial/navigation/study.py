"""The PPO vs A2C study of the short-range paper with stable-baselines3, resumable and logged.

One *run* is (env, reward mode, configuration, seed). :func:`train_run` trains it with SB3 on a
``DummyVecEnv`` (the envs are cheap, so one process steps them faster than subprocesses would),
writes the learning curve to ``curve.csv`` and checkpoints the model and its counters (the
callbacks of :mod:`~cso_tutorial.navigation.callbacks`) so that ``resume=True`` carries on where a
killed run stopped, and finally evaluates the policy on fixed seeded episodes
(:func:`evaluate_model`), both with its mean action (deterministic) and with sampled actions as in
training (torch seeded per episode).

Configurations (:data:`CONFIGS`), side by side, as a fair comparison needs (A2C's defaults suit
sparse rewards poorly):

* ``ppo_table1``: PPO with the paper's Table I values (n_steps 2279 with batch 64 leaves a
  truncated mini-batch; SB3 warns, as it did for the authors).
* ``ppo_default``: PPO with SB3's defaults.
* ``ppo_anneal``: PPO with SB3's defaults but the learning rate decayed linearly from 3e-4 to 0
  over the run (CleanRL's default), against the late-training collapse of a constant rate.
* ``ppo_batched``: ``ppo_anneal`` with rollouts of 512 steps per env and minibatches of 1024
  (SB3's default 64 makes 512 gradient steps per 16-env rollout of 2048 steps, each paying a
  fixed per-call cost; with 16 envs this is 8192 samples per rollout in 8 minibatches, the
  many-env setting of CleanRL's and SB3-zoo's continuous-control configurations).
* ``a2c_batched``: ``a2c_tuned`` for many envs: 32 steps per env per update (512 transitions
  with 16 envs), Adam at 7e-4 decayed linearly to 0, advantages normalised, GAE 0.95.
* ``a2c_default``: A2C with SB3's defaults (5-step returns, RMSprop, no advantage normalisation).
* ``a2c_tuned``: A2C with longer rollouts (64 steps), GAE 0.95, Adam and normalised advantages:
  5-step bootstrapped returns hardly carry a sparse goal reward back to the start, which is the
  usual reason A2C "never reaches the goal".

Curriculum (``curriculum=True``, the paper's phases of growing difficulty, section III.C.3): the
complex env starts with goals 1-3 m away, then 1-6 m after a third of the budget, then the full
1-10 m after two thirds (:class:`~cso_tutorial.navigation.callbacks.GoalCurriculum`). Runs made
before the goal distance was set through ``env_method`` kept 1-10 m goals throughout (see
:class:`~cso_tutorial.navigation.callbacks.GoalCurriculum`).

Off-policy (:data:`OFF_POLICY_CONFIGS`, beside :data:`CONFIGS`, which keeps the paper's PPO and
A2C comparison; :data:`ALGO_CONFIGS` holds both):

* ``sac``: SB3's SAC, a replay buffer of 300k steps, 10k uniformly random steps before learning,
  one gradient step per env step whatever ``n_envs`` (``gradient_steps=-1``), batch 256,
  automatic entropy tuning; SB3's [256, 256] networks. The replay buffer is checkpointed beside
  the model as a plain ``.npz`` (no pickle), so a resumed SAC run keeps its experience.
* ``sac_batched``: the same with 4 gradient steps per vectorised step (a quarter per env step
  with 16 envs), so a million env steps fit the time a PPO run of them takes.

Options (:class:`RunSpec` fields, ``study`` flags; all off by default, which is the study as it
was, bit for bit):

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
  SuccessCurriculum`, levels of :data:`CURRICULUM`) instead of by step count.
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
"""

from __future__ import annotations

import csv
import json
import math
import tempfile
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_open, atomic_path, atomic_write_text, check_output_dir
from . import ENV_IDS
from .checkpoints import LinearDecay, load_model, load_replay_buffer, save_replay_buffer
from .evaluate import evaluate, results_table, summarise
from .guide import check_guide
from .layouts import LAYOUT_SPLITS
from .observations import GOAL_BEARINGS, LIDAR_SCALES, NavObservation, ObservationOptions
from .policy import (
    CARD_SUFFIX,
    NORMALISATION_SUFFIX,
    LoadedPolicy,
    ObsNormalisation,
    load_policy,
    read_normalisation,
    save_policy,
    write_card,
)
from .runfiles import CHECKPOINTS, RunFile
from .warmstart import EXPERTS

#: The many-env PPO settings of the protocol runs (``ppo_batched``; ``ppo_wide`` builds on them).
_PPO_BATCHED = {"n_steps": 512, "batch_size": 1024, "learning_rate": "linear:3e-4"}
#: SAC's settings (``sac``; ``sac_batched`` changes only the gradient steps).
_SAC = {
    "learning_rate": 3e-4,
    "buffer_size": 300_000,
    "learning_starts": 10_000,
    "batch_size": 256,
    "tau": 0.005,
    "gamma": 0.99,
    "train_freq": 1,
    "gradient_steps": -1,
    "ent_coef": "auto",
}

#: SB3 class name and keyword arguments of each configuration of the paper's comparison.
CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "ppo_table1": (
        "PPO",
        {
            "learning_rate": 1.177e-4,
            "n_steps": 2279,
            "batch_size": 64,
            "gamma": 0.9880615,
            "clip_range": 0.1482,
            "gae_lambda": 0.9435888,
            "ent_coef": 9.68e-5,
            "vf_coef": 0.6330533,
        },
    ),
    "ppo_default": ("PPO", {}),
    "ppo_anneal": ("PPO", {"learning_rate": "linear:3e-4"}),
    "ppo_batched": ("PPO", _PPO_BATCHED),
    # ppo_batched with SB3's SAC-sized [256, 256] networks and an initial action std of
    # exp(-1) = 0.37 instead of 1: a warm-started mean is not drowned in exploration noise
    "ppo_wide": (
        "PPO",
        _PPO_BATCHED | {"policy_kwargs": {"net_arch": [256, 256], "log_std_init": -1.0}},
    ),
    "a2c_default": ("A2C", {}),
    "a2c_batched": (
        "A2C",
        {
            "n_steps": 32,
            "gae_lambda": 0.95,
            "learning_rate": "linear:7e-4",
            "use_rms_prop": False,
            "normalize_advantage": True,
            "ent_coef": 0.0,
            "max_grad_norm": 0.5,
        },
    ),
    "a2c_tuned": (
        "A2C",
        {
            "n_steps": 64,
            "gae_lambda": 0.95,
            "learning_rate": 3e-4,
            "use_rms_prop": False,
            "normalize_advantage": True,
            "ent_coef": 0.0,
            "max_grad_norm": 0.5,
        },
    ),
}
#: What ``study`` trains by default: the paper's comparison (``ppo_batched`` and ``a2c_batched``
#: are the many-env settings of the protocol runs, asked for by name).
DEFAULT_CONFIGS = tuple(c for c in CONFIGS if c not in ("ppo_batched", "ppo_wide", "a2c_batched"))
#: Off-policy configurations (see the module text), kept apart from the paper's PPO/A2C ones.
OFF_POLICY_CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "sac": ("SAC", _SAC),
    # SB3 counts train_freq in vectorised steps: with 16 envs, 4 gradient steps per 16 env steps
    "sac_batched": ("SAC", _SAC | {"gradient_steps": 4}),
}
#: Every configuration the study trains.
ALGO_CONFIGS: dict[str, tuple[str, dict[str, Any]]] = CONFIGS | OFF_POLICY_CONFIGS
ENVS = tuple(ENV_IDS)  # "complex", "simple"
#: Seeds of the fixed evaluation episodes (never used by a training env's reset).
EVAL_SEED0 = 1_000_000
#: Seeds of the validation episodes that pick the best checkpoint (disjoint from the test seeds).
VALID_SEED0 = 2_000_000
#: Seeds of the gap follower's behaviour-cloning episodes (disjoint from both).
BC_SEED0 = 3_000_000
#: Goal-distance phases of the curriculum: (fraction of the budget where it starts, (min, max) m).
CURRICULUM = ((0.0, (1.0, 3.0)), (1 / 3, (1.0, 6.0)), (2 / 3, (1.0, 10.0)))
#: The success-rate curriculum: thresholds to move up and down, and its window of episodes.
SUCCESS_UP, SUCCESS_DOWN, SUCCESS_WINDOW = 0.9, 0.5, 100
#: Values of the options of :class:`RunSpec`.
CURRICULA = (False, True, "steps", "success")
LAYOUTS = ("fixed", "procedural")
MAX_FRAME_STACK = 8
MAX_N_ENVS = 64
MAX_UPDATE_THREADS = 4
#: The least value of each integer count of :class:`RunSpec` that has no check of its own.
COUNT_MINIMA = {
    "seed": 0,
    "log_every": 1,
    "checkpoint_every": 1,
    "select_every": 0,
    "select_episodes": 1,
}


@dataclass
class RunSpec:
    """One training run.

    Attributes:
        env: ``"simple"`` or ``"complex"``.
        config: A key of :data:`ALGO_CONFIGS`.
        reward: ``"sparse"`` or ``"shaped"``.
        seed: Seed of the model and of the training envs.
        timesteps: Total environment steps.
        n_envs: Envs stepped together in one process (``DummyVecEnv``), 1 to 64.
        curriculum: False; True (or ``"steps"``, stored as True): :data:`CURRICULUM`'s phases by
            step count; ``"success"``: its goal distances by training success rate
            (``SUCCESS_UP``, ``SUCCESS_DOWN`` over ``SUCCESS_WINDOW`` episodes). Complex env only.
        eval_episodes: Fixed seeded evaluation episodes after training.
        log_every: Steps between learning-curve rows.
        checkpoint_every: Steps between checkpoints.
        select_every: Steps between validations of the current policy on ``select_episodes``
            seeded episodes (sampled actions, seeds from ``VALID_SEED0``, disjoint from the test
            seeds; split among the env workers when there are several, with the same results,
            :func:`validate_model`); the best one is kept as ``best_model.zip`` and evaluated beside
            the final model. 0 turns it off.
        select_episodes: Validation episodes per selection.
        layouts: ``"fixed"`` (the pool of 16 hospital layouts, held-out pool for evaluation) or
            ``"procedural"`` (complex env: train / validation / test splits, see the module).
        episodes_per_layout: Procedural layouts: unseeded training episodes per drawn layout.
        shaping_weight: Weight of the potential-based shaping term (0: off); sparse reward only.
        shaping_gamma: None (the agent's discount: potential-based for the discounted task) or a
            number in (0, 1]; 1 pays the pure progress ``Phi(s') - Phi(s)``, whose episode sum
            telescopes to ``Phi(s_T) - Phi(s_0)`` with no per-step bonus for staying far away.
        shaping_anneal_steps: None, or run steps (all envs together) over which the weight falls
            linearly to 0.
        prev_action: Append the previous action to the observation.
        goal_bearing: ``"angle"`` or ``"cos_sin"``.
        lidar: ``"linear"`` (the paper's ``range / 10``) or ``"log"`` (``ln(range)``); complex
            env only.
        guide: ``"none"`` (the paper's goal in the observation), ``"map"`` or ``"map_route"``
            (the waypoint of :class:`~cso_tutorial.navigation.guide.MapGuide`, Fast Marching on
            the robot's own lidar map, in its place, replanning on new marks or on new marks
            near its route; complex env only). The training, validation and test envs all get
            it: it is part of what the policy observes.
        frame_stack: Observations stacked (``VecFrameStack``), 1 to 8 (1: none).
        normalize: ``VecNormalize`` of the observations (not the reward), over the stack.
        bc_episodes: Expert episodes of the behaviour-cloning warm start (0: none), and the
            student's episodes of each DAgger round.
        bc_epochs: Epochs of its fit (of each round's fit).
        bc_expert: The expert, ``"gap"`` (the gap follower) or ``"geodesic"`` (the privileged
            :class:`~cso_tutorial.navigation.baseline.GeodesicExpert`; complex env only).
        dagger_rounds: DAgger rounds after the first fit (0: plain behaviour cloning).
        env_workers: Processes that step the training envs: 1 (``DummyVecEnv``, in the training
            process) or more (:class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv`, each
            worker stepping a slice of the ``n_envs`` in sequence). It changes the speed, not the
            transitions, so it is not part of the run's name.
        batched_env: Step the training envs' physics and lidar for all envs of a process in one
            numpy pass (:class:`~cso_tutorial.navigation.vec.BatchedNavVecEnv`; complex env
            only). Evaluation envs are never batched. The motion equals pymunk's to rounding
            until a contact (which ends the episode), so the transitions are the same up to
            rounding, not bit for bit: it is part of the name (``batchenv``).
        update_threads: Torch threads of the gradient updates, 1 to 4 (the rollouts always use
            one). The env workers idle while the model updates, so a second thread there takes
            nothing from them; the sums run in another order, so the weights are the same only
            to rounding: it is part of the name (``upd2``).
        extra: Keyword arguments for the SB3 algorithm, over the configuration's.

    Raises:
        ValueError: A field outside its values (the message names it and what it allows).
    """

    env: str
    config: str
    reward: str = "sparse"
    seed: int = 0
    timesteps: int = 100_000
    n_envs: int = 2
    curriculum: bool | str = False
    eval_episodes: int = 100
    log_every: int = 5_000
    checkpoint_every: int = 50_000
    select_every: int = 0
    select_episodes: int = 50
    layouts: str = "fixed"
    episodes_per_layout: int = 1
    shaping_weight: float = 0.0
    shaping_anneal_steps: int | None = None
    shaping_gamma: float | None = None
    prev_action: bool = False
    goal_bearing: str = "angle"
    lidar: str = "linear"
    guide: str = "none"
    frame_stack: int = 1
    normalize: bool = False
    bc_episodes: int = 0
    bc_epochs: int = 10
    bc_expert: str = "gap"
    dagger_rounds: int = 0
    env_workers: int = 1
    batched_env: bool = False
    update_threads: int = 1
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.env not in ENVS:
            raise ValueError(f"env must be one of {ENVS}, got {self.env!r}")
        if self.config not in ALGO_CONFIGS:
            raise ValueError(f"config must be one of {tuple(ALGO_CONFIGS)}, got {self.config!r}")
        if self.reward not in ("sparse", "shaped"):
            raise ValueError(f"reward must be 'sparse' or 'shaped', got {self.reward!r}")
        if not (isinstance(self.curriculum, bool) or self.curriculum in CURRICULA[2:]):
            raise ValueError(f"curriculum must be one of {CURRICULA}, got {self.curriculum!r}")
        if self.curriculum == "steps":
            self.curriculum = True
        if self.curriculum and self.env != "complex":
            raise ValueError("curriculum applies to env='complex' only")
        self._check_counts()
        if self.timesteps < 1 or self.n_envs < 1 or self.eval_episodes < 1:
            raise ValueError("timesteps, n_envs and eval_episodes must be >= 1")
        if self.n_envs > MAX_N_ENVS:
            raise ValueError(f"n_envs must be in [1, {MAX_N_ENVS}], got {self.n_envs}")
        w = self.env_workers
        if not _is_int(w) or not 1 <= w <= self.n_envs:
            raise ValueError(f"env_workers must be an int in [1, n_envs={self.n_envs}], got {w!r}")
        if not isinstance(self.batched_env, bool):
            raise ValueError(f"batched_env must be True or False, got {self.batched_env!r}")
        if self.batched_env and self.env != "complex":
            raise ValueError("batched_env applies to env='complex' only (it batches the lidar)")
        t = self.update_threads
        if not _is_int(t) or not 1 <= t <= MAX_UPDATE_THREADS:
            raise ValueError(
                f"update_threads must be an int in [1, {MAX_UPDATE_THREADS}], got {t!r}"
            )
        self._check_layouts()
        self._check_shaping()
        self._check_observation()
        self._check_warm_start()

    def _check_counts(self) -> None:
        """The counts are ints (a spec.json may hold anything): the steps, envs and evaluation
        episodes (their ranges checked after), the seed, the intervals and the validation
        episodes within theirs (``select_every`` 0: off); ``extra`` a dict."""
        for name in ("timesteps", "n_envs", "eval_episodes"):
            if not _is_int(getattr(self, name)):
                raise ValueError(f"{name} must be an int, got {getattr(self, name)!r}")
        for name, low in COUNT_MINIMA.items():
            if not _is_int(getattr(self, name)) or getattr(self, name) < low:
                raise ValueError(f"{name} must be an int >= {low}, got {getattr(self, name)!r}")
        if not isinstance(self.extra, dict):
            raise ValueError(f"extra must be a dict of SB3 arguments, got {self.extra!r}")

    def _check_layouts(self) -> None:
        if self.layouts not in LAYOUTS:
            raise ValueError(f"layouts must be one of {LAYOUTS}, got {self.layouts!r}")
        if self.layouts == "procedural" and self.env != "complex":
            raise ValueError("layouts='procedural' applies to env='complex' only")
        epl = self.episodes_per_layout
        if not _is_int(epl) or epl < 1:
            raise ValueError(f"episodes_per_layout must be an int >= 1, got {epl!r}")
        if self.episodes_per_layout > 1 and self.layouts != "procedural":
            raise ValueError("episodes_per_layout > 1 needs layouts='procedural'")

    def _check_shaping(self) -> None:
        w = self.shaping_weight
        if isinstance(w, bool) or not isinstance(w, int | float) or not math.isfinite(w) or w < 0:
            raise ValueError(f"shaping_weight must be a finite number >= 0, got {w!r}")
        if w > 0 and self.reward != "sparse":
            raise ValueError(
                "shaping_weight > 0 shapes the sparse reward: reward must be 'sparse', got "
                f"{self.reward!r}"
            )
        n = self.shaping_anneal_steps
        if n is not None and (not _is_int(n) or n < 1):
            raise ValueError(f"shaping_anneal_steps must be None or an int >= 1, got {n!r}")
        if n is not None and w == 0:
            raise ValueError("shaping_anneal_steps needs shaping_weight > 0")
        g = self.shaping_gamma
        if g is not None:
            if isinstance(g, bool) or not isinstance(g, int | float) or not 0 < g <= 1:
                raise ValueError(f"shaping_gamma must be None or a number in (0, 1], got {g!r}")
            if w == 0:
                raise ValueError("shaping_gamma needs shaping_weight > 0")

    def _check_observation(self) -> None:
        if not isinstance(self.prev_action, bool):
            raise ValueError(f"prev_action must be True or False, got {self.prev_action!r}")
        if self.goal_bearing not in GOAL_BEARINGS:
            raise ValueError(
                f"goal_bearing must be one of {GOAL_BEARINGS}, got {self.goal_bearing!r}"
            )
        if not _is_int(self.frame_stack) or not 1 <= self.frame_stack <= MAX_FRAME_STACK:
            raise ValueError(
                f"frame_stack must be an int in [1, {MAX_FRAME_STACK}], got {self.frame_stack!r}"
            )
        if not isinstance(self.normalize, bool):
            raise ValueError(f"normalize must be True or False, got {self.normalize!r}")
        if self.lidar not in LIDAR_SCALES:
            raise ValueError(f"lidar must be one of {LIDAR_SCALES}, got {self.lidar!r}")
        if self.lidar != "linear" and self.env != "complex":
            raise ValueError("lidar='log' applies to env='complex' only (the simple env has none)")
        check_guide(self.guide)
        if self.guide != "none" and self.env != "complex":
            raise ValueError(
                f"guide={self.guide!r} applies to env='complex' only (it maps the lidar)"
            )

    def _check_warm_start(self) -> None:
        if not _is_int(self.bc_episodes) or self.bc_episodes < 0:
            raise ValueError(f"bc_episodes must be an int >= 0, got {self.bc_episodes!r}")
        if not _is_int(self.bc_epochs) or self.bc_epochs < 1:
            raise ValueError(f"bc_epochs must be an int >= 1, got {self.bc_epochs!r}")
        if self.bc_expert not in EXPERTS:
            raise ValueError(f"bc_expert must be one of {EXPERTS}, got {self.bc_expert!r}")
        if self.bc_expert == "geodesic" and self.env != "complex":
            raise ValueError("bc_expert='geodesic' needs env='complex' (a map to plan on)")
        n = self.dagger_rounds
        if not _is_int(n) or n < 0:
            raise ValueError(f"dagger_rounds must be an int >= 0, got {n!r}")
        if (n > 0 or self.bc_expert != "gap") and self.bc_episodes == 0:
            raise ValueError("bc_expert and dagger_rounds need bc_episodes > 0")

    @property
    def name(self) -> str:
        """The run folder's name: env, reward, configuration, the options that are not off, seed
        (a run with every option off keeps the name it had before the options existed)."""
        parts = [self.env, self.reward, self.config]
        if self.curriculum:
            parts.append("curriculum" if self.curriculum is True else "curriculum-success")
        if self.layouts == "procedural":
            epl = self.episodes_per_layout
            parts.append("procedural" + (f"-epl{epl}" if epl > 1 else ""))
        if self.shaping_weight > 0:
            n, g = self.shaping_anneal_steps, self.shaping_gamma
            parts.append(
                f"pbs{self.shaping_weight:g}"
                + (f"-anneal{n}" if n else "")
                + (f"-g{g:g}" if g is not None else "")
            )
        if self.prev_action:
            parts.append("prevact")
        if self.goal_bearing != "angle":
            parts.append(self.goal_bearing.replace("_", ""))
        if self.lidar != "linear":
            parts.append(f"{self.lidar}lidar")
        if self.guide != "none":  # "mapguide", "mapguide-route"
            parts.append("mapguide" + ("" if self.guide == "map" else "-route"))
        if self.frame_stack > 1:
            parts.append(f"stack{self.frame_stack}")
        if self.normalize:
            parts.append("vecnorm")
        if self.bc_episodes:
            epochs = f"-e{self.bc_epochs}" if self.bc_epochs != 10 else ""
            expert = "-geo" if self.bc_expert == "geodesic" else ""
            dagger = f"-dagger{self.dagger_rounds}" if self.dagger_rounds else ""
            parts.append(f"bc{self.bc_episodes}{epochs}{expert}{dagger}")
        if self.batched_env:
            parts.append("batchenv")
        if self.update_threads > 1:
            parts.append(f"upd{self.update_threads}")
        return "_".join(parts) + f"_s{self.seed}"

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunSpec:
        """The spec of a run's ``spec.json`` (older files lack the newer fields: defaults).

        Raises:
            ValueError: A field that is not a RunSpec field, ``env`` or ``config`` missing, or a
                field outside its values.
        """
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"field {unknown[0]!r} is not a run spec field; allowed: "
                + ", ".join(cls.__dataclass_fields__)
            )
        for key in ("env", "config"):
            if key not in data:
                raise ValueError(f"field {key!r} is missing")
        return cls(**data)

    @property
    def algo_kwargs(self) -> dict[str, Any]:
        """The SB3 keyword arguments: the configuration's, overridden by ``extra``."""
        return dict(ALGO_CONFIGS[self.config][1]) | self.extra

    @property
    def off_policy(self) -> bool:
        """True for a replay-buffer algorithm (SAC)."""
        return ALGO_CONFIGS[self.config][0] == "SAC"

    @property
    def gamma(self) -> float:
        """The agent's discount (the shaping term uses it, as the theorem requires)."""
        return float(self.algo_kwargs.get("gamma", 0.99))

    @property
    def observation(self) -> ObservationOptions:
        """The run's observation options."""
        return ObservationOptions(self.prev_action, self.goal_bearing, self.lidar, self.guide)

    def split(self, purpose: str) -> str | None:
        """The layout split of ``purpose`` (``"train"``, ``"validation"``, ``"test"``), or None
        for the fixed pool."""
        if purpose not in LAYOUT_SPLITS:
            raise ValueError(f"purpose must be one of {tuple(LAYOUT_SPLITS)}, got {purpose!r}")
        return purpose if self.layouts == "procedural" else None


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def read_run_spec(path: str | Path) -> RunSpec:
    """The :class:`RunSpec` of a run's ``spec.json``, checked.

    Raises:
        FileNotFoundError: No such file.
        ValueError: Not a JSON object, or a field that is unknown, missing or outside its values;
            the message names the file and the field.
    """
    data = RunFile.read(path).data
    try:
        return RunSpec.from_json(data)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


#: Spec fields a resume may change: training longer continues the same run.
RESUMABLE_CHANGES = ("timesteps",)


def check_resume_spec(spec: RunSpec, out: str | Path) -> None:
    """Refuse to resume ``out/<spec.name>/`` with a spec other than the one it was trained with
    (its ``spec.json``); only :data:`RESUMABLE_CHANGES` may differ. A folder without a
    ``spec.json`` has nothing to compare.

    Raises:
        ValueError: naming the file, the first field that differs and both values.
    """
    path = Path(out) / spec.name / "spec.json"
    if not path.is_file():
        return
    held, asked = asdict(read_run_spec(path)), asdict(spec)
    for name, value in asked.items():
        if name not in RESUMABLE_CHANGES and held.get(name) != value:
            raise ValueError(
                f"{path}: the run was trained with {name} = {held.get(name)!r}, this call "
                f"asks for {value!r}; resuming would mix the two: use another --out, or the "
                "run's own settings"
            )


def env_options(spec: RunSpec, purpose: str = "train") -> dict[str, Any]:
    """Keyword arguments of the run's env for ``purpose``.

    ``"train"``: the training envs (reward mode, training split, episodes per layout, the
    shaping with the agent's discount; ``shaping_anneal_steps`` shared out over the envs, each
    counting its own steps). ``"validation"``, ``"test"``: evaluation envs, the reward mode and
    that split only (the paper's task, unshaped). Only the options that are on appear, so a run
    with all of them off builds its envs as before.
    """
    kwargs: dict[str, Any] = {"reward_mode": spec.reward}
    if spec.guide != "none":
        kwargs["guide"] = spec.guide
    split = spec.split(purpose)
    if split is not None:
        kwargs["layout_split"] = split
        if purpose == "train" and spec.episodes_per_layout > 1:
            kwargs["episodes_per_layout"] = spec.episodes_per_layout
    if purpose == "train" and spec.shaping_weight > 0:
        kwargs["shaping_weight"] = float(spec.shaping_weight)
        kwargs["shaping_gamma"] = spec.gamma if spec.shaping_gamma is None else spec.shaping_gamma
        if spec.shaping_anneal_steps is not None:
            kwargs["shaping_anneal_steps"] = math.ceil(spec.shaping_anneal_steps / spec.n_envs)
    return kwargs


def make_env(spec: RunSpec, purpose: str = "train", observe: bool = True, **env_kwargs):
    """A gymnasium env of the run for ``purpose`` (:func:`env_options`, updated by
    ``env_kwargs``), behind :class:`~cso_tutorial.navigation.observations.NavObservation` when
    ``observe`` and the run has observation options."""
    import gymnasium as gym

    env = gym.make(ENV_IDS[spec.env], **(env_options(spec, purpose) | env_kwargs))
    if observe and not spec.observation.identity:
        env = NavObservation(env, spec.observation)
    return env


def make_vec_env(spec: RunSpec):
    """``spec.n_envs`` Monitor-wrapped training envs in a ``DummyVecEnv`` (``env_workers=1``) or a
    :class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv` (more), seeded from
    ``spec.seed``; behind ``VecFrameStack`` (``frame_stack > 1``) and then ``VecNormalize``
    (``normalize``: observations only, statistics over the whole stack).

    The order puts ``VecNormalize`` outermost, where SB3's off-policy algorithms need it (they
    store its unnormalised observations, which must be the stacked ones, in the replay buffer).
    The reward is left as it is: it is already in [-1, 1] plus the shaping, and the runs compare
    on one scale.
    """
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

    from .vec import BatchedNavVecEnv, GroupedSubprocVecEnv

    grouped = spec.env_workers > 1
    if grouped:
        cls, kwargs = GroupedSubprocVecEnv, {"n_workers": spec.env_workers}
        if spec.batched_env:
            kwargs["batched"] = True
    else:
        cls, kwargs = (BatchedNavVecEnv if spec.batched_env else DummyVecEnv), None
    venv = sb3_make_vec_env(
        partial(make_env, spec),
        n_envs=spec.n_envs,
        seed=spec.seed,
        vec_env_cls=cls,
        vec_env_kwargs=kwargs,
        monitor_kwargs={"info_keywords": ("is_success",)},
    )
    if spec.frame_stack > 1:
        venv = VecFrameStack(venv, spec.frame_stack)
    if spec.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=spec.gamma)
    return venv


def vec_normalize(venv):
    """The ``VecNormalize`` in ``venv``'s wrappers, or None."""
    from stable_baselines3.common.vec_env import unwrap_vec_normalize

    return unwrap_vec_normalize(venv)


def base_envs(venv) -> list:
    """The unwrapped navigation envs of a ``DummyVecEnv`` (under any VecEnv wrappers); the envs of
    a :class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv` live in its workers: reach them
    with ``env_method``."""
    return [e.unwrapped for e in venv.unwrapped.envs]


def run_learning_rate(spec: RunSpec) -> float | LinearDecay | None:
    """The run's learning rate: a float, a :class:`LinearDecay` for ``"linear:<start>"``, or None
    for SB3's default (the configuration's value, overridden by ``spec.extra``)."""
    lr = spec.algo_kwargs.get("learning_rate")
    if isinstance(lr, str) and lr.startswith("linear:"):
        return LinearDecay(float(lr.split(":", 1)[1]))
    return lr


def build_model(spec: RunSpec, env, device: str = "cpu"):
    """A fresh SB3 model of the run's configuration on ``env``."""
    import stable_baselines3 as sb3

    algo = ALGO_CONFIGS[spec.config][0]
    kwargs = spec.algo_kwargs
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = run_learning_rate(spec)
    return getattr(sb3, algo)("MlpPolicy", env, seed=spec.seed, device=device, verbose=0, **kwargs)


def run_policy(model, spec: RunSpec, venv, path: str | Path = "model.zip") -> LoadedPolicy:
    """The live ``model`` with the run's observation pipeline, acting on raw env observations
    as :func:`~cso_tutorial.navigation.policy.load_policy` of its saved zip would (the current
    ``VecNormalize`` statistics, copied)."""
    norm = vec_normalize(venv)
    stats = None if norm is None else ObsNormalisation.from_vec_normalize(norm)
    return LoadedPolicy(model, Path(path), spec.frame_stack, stats, observation=spec.observation)


def save_run_policy(model, path: Path, spec: RunSpec, venv) -> None:
    """Save ``model`` to ``path`` with its card and normalisation (:func:`save_policy`)."""
    save_policy(
        model,
        path,
        normalisation=vec_normalize(venv),
        frame_stack=spec.frame_stack,
        observation=spec.observation,
    )


#: SAC's replay buffer beside the checkpoint.
REPLAY_FILE = "replay_buffer.npz"


def save_checkpoint(model, path: Path, spec: RunSpec, venv) -> None:
    """:func:`save_run_policy`, plus the replay buffer (:data:`REPLAY_FILE`) of an off-policy
    run, so a resumed run keeps its experience."""
    save_run_policy(model, path, spec, venv)
    if spec.off_policy:
        save_replay_buffer(model, path.with_name(REPLAY_FILE))


def evaluate_model(
    model,
    env_kind: str,
    episodes: int,
    reward: str = "sparse",
    layout_seed: int = 0,
    seed0: int = EVAL_SEED0,
    deterministic: bool = True,
    layout_split: str | None = None,
    guide: str = "none",
) -> tuple[dict, list]:
    """Evaluation on ``episodes`` fixed seeds (``seed0``, ``seed0 + 1``, ...).

    ``model`` is anything with an SB3-style ``predict``: an SB3 model fed the raw observation,
    or a :class:`~cso_tutorial.navigation.policy.LoadedPolicy` (:func:`run_policy`,
    :func:`~cso_tutorial.navigation.policy.load_policy`) for a model trained with observation
    options. ``deterministic=True`` drives the Gaussian policy's mean action; ``False`` samples
    actions as in training, with torch's generator seeded per episode (see
    :func:`~cso_tutorial.navigation.evaluate.run_episode`). ``layout_seed`` other than 0
    evaluates on held-out hospital layouts, ``layout_split`` on a procedural split (complex env
    only, one or the other); ``guide="map"`` gives the complex env the map guide (a model
    trained with it observes the waypoint, not the goal). Returns
    :func:`~cso_tutorial.navigation.evaluate.summarise`'s dict and the episodes.
    """
    import gymnasium as gym

    kwargs: dict[str, Any] = {"reward_mode": reward}
    if env_kind == "complex":
        kwargs["layout_seed"] = layout_seed
        if layout_split is not None:
            kwargs["layout_split"] = layout_split
        if check_guide(guide) != "none":
            kwargs["guide"] = guide
    env = gym.make(ENV_IDS[env_kind], **kwargs)
    results = evaluate(env, model, range(seed0, seed0 + episodes), deterministic)
    env.close()
    return summarise(results), results


def _evaluate_all(policy, spec: RunSpec, report: dict, prefix: str) -> tuple[dict, list]:
    """Fill ``report[prefix + "eval..."]``: deterministic and stochastic, on the training layouts
    (the test split for procedural layouts) and, for the complex env, on the held-out fixed pool.
    Returns the deterministic summary and episodes."""
    split = spec.split("test")
    guide = spec.guide
    summary, results = evaluate_model(
        policy, spec.env, spec.eval_episodes, spec.reward, layout_split=split, guide=guide
    )
    report[f"{prefix}eval"] = summary
    report[f"{prefix}eval_stochastic"], _ = evaluate_model(
        policy,
        spec.env,
        spec.eval_episodes,
        spec.reward,
        deterministic=False,
        layout_split=split,
        guide=guide,
    )
    if spec.env == "complex":
        for mode, det in (("", True), ("_stochastic", False)):
            report[f"{prefix}eval_heldout_layouts{mode}"], _ = evaluate_model(
                policy,
                spec.env,
                spec.eval_episodes,
                spec.reward,
                layout_seed=1000,
                deterministic=det,
                guide=guide,
            )
    return summary, results


#: Files of a run that a fresh (not resumed) start deletes.
STALE_FILES = (
    "curve.csv",
    "state.json",
    "eval.json",
    "best.json",
    "best_model.zip",
    "selection.csv",
    "curriculum.csv",
    "bc.json",
    REPLAY_FILE,
    "model.policy.json",
    "model" + NORMALISATION_SUFFIX,
    "best_model.policy.json",
    "best_model" + NORMALISATION_SUFFIX,
)


@dataclass
class _Progress:
    """Where a run stands: steps done, training wall time (seconds), episodes finished, the
    success-rate curriculum's level."""

    timesteps: int = 0
    wall_s: float = 0.0
    episodes: int = 0
    curriculum_level: int = 0


def _start_or_resume(spec: RunSpec, run_dir: Path, env, resume: bool, log) -> tuple[Any, _Progress]:
    """Step 1 of :func:`train_run`: the model to train, from the checkpoint or fresh.

    Resuming needs ``state.json`` and ``model.zip``; it restores the normalisation statistics,
    SAC's replay buffer and the shaping's annealing clock too. A fresh start deletes the run's
    :data:`STALE_FILES` first, then runs the behaviour-cloning warm start if asked.
    """
    state_path = run_dir / "state.json"
    if resume and state_path.exists() and (run_dir / "model.zip").exists():
        state = json.loads(state_path.read_text())
        progress = _Progress(
            state["timesteps"], state["wall_s"], state["episodes"], state.get("curriculum_level", 0)
        )
        model = resume_model(spec, run_dir, env, progress.timesteps)
        log(f"{spec.name}: resuming at {progress.timesteps} steps ({progress.wall_s:.0f} s so far)")
        return model, progress
    if resume:
        log(f"{spec.name}: no checkpoint in {run_dir}, starting fresh")
    for stale in STALE_FILES:
        (run_dir / stale).unlink(missing_ok=True)
    model = build_model(spec, env)
    if spec.bc_episodes > 0:
        bc = warm_start(model, spec, env)
        atomic_write_text(run_dir / "bc.json", json.dumps(bc, indent=1))
        log(f"{spec.name}: behaviour cloning MSE {bc['mse_before']:.4f} -> {bc['mse_after']:.4f}")
    return model, _Progress()


def resume_model(spec: RunSpec, run_dir: Path, env, timesteps: int):
    """The checkpointed ``run_dir/model.zip`` on the training ``env`` (:func:`make_vec_env`),
    with the env's state restored: the ``VecNormalize`` statistics (from the checkpoint's JSON
    file), SAC's replay buffer (:data:`REPLAY_FILE`, if present) and each env's step count
    ``timesteps // n_envs``, the clock of the shaping's annealing.

    Raises:
        FileNotFoundError: ``normalize`` is on but the checkpoint has no normalisation file.
    """
    norm = vec_normalize(env)
    if norm is not None:
        stats = read_normalisation(run_dir / ("model" + NORMALISATION_SUFFIX))
        norm.obs_rms.mean, norm.obs_rms.var = stats.mean.copy(), stats.var.copy()
        norm.obs_rms.count = stats.count
    kwargs: dict[str, Any] = {"learning_rate": run_learning_rate(spec)}
    if spec.off_policy:
        kwargs["train_freq"] = spec.algo_kwargs.get("train_freq", 1)
    model = load_model(run_dir / "model.zip", env=env, **kwargs)
    if spec.off_policy and (run_dir / REPLAY_FILE).exists():
        load_replay_buffer(model, run_dir / REPLAY_FILE)
    # the annealing clock: each env has made its share of the steps
    env.env_method("set_total_steps", int(timesteps) // spec.n_envs)
    return model


def warm_start(model, spec: RunSpec, env) -> dict[str, Any]:
    """Behaviour cloning of ``spec.bc_expert`` before RL (:mod:`~cso_tutorial.navigation.
    warmstart`), then ``spec.dagger_rounds`` rounds of DAgger.

    Round 0: the expert drives ``spec.bc_episodes`` episodes in the run's training env (seeds
    from :data:`BC_SEED0`). Round ``r >= 1``: the deterministic student drives the next
    ``bc_episodes`` seeds and the expert labels its states. After each round the model is fitted
    on every label so far. With ``normalize`` the ``VecNormalize`` statistics are updated with each
    round's inputs first (as if they had been training observations), so the model is fitted on
    what it will see.

    Returns:
        The last fit's numbers (:func:`~cso_tutorial.navigation.warmstart.behaviour_clone`),
        ``episodes`` (of round 0), ``expert_success_rate`` (round 0), ``env_steps`` (of all
        rounds: the warm start's share of the run's experience) and ``rounds`` (per round: the
        driver, its success rate, the samples and the fit).
    """
    from .warmstart import behaviour_clone, expert_demonstrations

    pipeline = LoadedPolicy(
        model, Path("model.zip"), spec.frame_stack, None, observation=spec.observation
    )
    make = partial(make_env, spec, observe=False)
    norm = vec_normalize(env)
    inputs, actions, rounds, student = [], [], [], None
    for r in range(spec.dagger_rounds + 1):
        seed0 = BC_SEED0 + r * spec.bc_episodes
        demo = expert_demonstrations(
            make, pipeline, spec.bc_episodes, seed0, spec.bc_expert, student
        )
        inputs.append(demo.inputs)
        actions.append(demo.actions)
        stats = None
        if norm is not None:
            norm.obs_rms.update(demo.inputs.astype("float64"))
            stats = ObsNormalisation.from_vec_normalize(norm)
        x = np.concatenate(inputs)
        fit = behaviour_clone(
            model,
            x if stats is None else stats.apply(x),
            np.concatenate(actions),
            epochs=spec.bc_epochs,
            seed=spec.seed + r,
        )
        rate = demo.successes / demo.episodes
        driver = "expert" if student is None else "student"
        rounds.append({"round": r, "driver": driver, "success_rate": rate} | fit)
        student = partial(_student_action, model, stats)
    return fit | {
        "episodes": spec.bc_episodes,
        "expert_success_rate": rounds[0]["success_rate"],
        "env_steps": int(sum(len(x) for x in inputs)),
        "rounds": rounds,
    }


def _student_action(model, stats: ObsNormalisation | None, x: np.ndarray) -> np.ndarray:
    """The model's deterministic action for the un-normalised model input ``x``."""
    x = x if stats is None else stats.apply(x)
    action, _ = model.predict(x.reshape(model.observation_space.shape), deterministic=True)
    return action


def _learn(model, spec: RunSpec, run_dir: Path, progress: _Progress, progress_bar: bool) -> float:
    """Step 2 of :func:`train_run`: train the remaining steps with the study's callbacks.

    Returns:
        The run's training wall time in seconds (all sessions), as checkpointed.
    """
    from .callbacks import BestCheckpoint, Checkpointer, CurveLogger, UpdateThreads

    env = model.get_env()
    curve = CurveLogger(
        run_dir / "curve.csv",
        spec.log_every,
        wall_offset=progress.wall_s,
        episodes=progress.episodes,
    )
    curriculum, state = _curriculum(spec, run_dir, progress, env)
    save = partial(save_checkpoint, spec=spec, venv=env)
    ckpt = Checkpointer(run_dir, spec.checkpoint_every, curve, save=save, state=state)
    callbacks: list = [curve, ckpt, *curriculum]
    if spec.update_threads > 1:
        callbacks.append(UpdateThreads(spec.update_threads))
    if spec.select_every > 0:
        validate = partial(validate_model, spec=spec)
        keep = partial(save_run_policy, spec=spec, venv=env)
        callbacks.append(BestCheckpoint(run_dir, spec.select_every, validate, save=keep))
    remaining = spec.timesteps - progress.timesteps
    if remaining > 0:
        model.learn(
            remaining,
            callback=callbacks,
            reset_num_timesteps=progress.timesteps == 0,
            progress_bar=progress_bar,
        )
        curve.write_row()
        ckpt.save()
    state_path = run_dir / "state.json"
    return json.loads(state_path.read_text())["wall_s"] if state_path.exists() else progress.wall_s


def _curriculum(spec: RunSpec, run_dir: Path, progress: _Progress, env) -> tuple[list, Any]:
    """The curriculum callback of the run (none, by steps or by success rate) and the
    ``state()`` of its counters for the checkpoint (or None). The training envs get the goal
    distance it starts with before training starts, so their first episodes have it too."""
    from .callbacks import (
        GoalCurriculum,
        SuccessCurriculum,
        SuccessRateCurriculum,
        set_goal_distance,
    )

    if spec.curriculum is True:
        by_steps = GoalCurriculum(spec.timesteps, CURRICULUM)
        set_goal_distance(env, by_steps.goal_distance_at(progress.timesteps))
        return [by_steps], None
    if spec.curriculum != "success":
        return [], None
    levels = [dist for _, dist in CURRICULUM]
    rule = SuccessCurriculum(
        levels, SUCCESS_UP, SUCCESS_DOWN, SUCCESS_WINDOW, progress.curriculum_level
    )
    set_goal_distance(env, rule.goal_distance)
    callback = SuccessRateCurriculum(rule, run_dir / "curriculum.csv", progress.episodes)
    return [callback], lambda: {"curriculum_level": rule.level}


def validate_model(model, spec: RunSpec) -> float:
    """Success rate of ``model`` on the validation episodes (sampled actions; the validation
    split for procedural layouts).

    With env workers (:class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv`), which wait
    while the model validates, the episodes are split among them (:func:`validation_part`): the
    same episodes, each seeded as in one process, and the training process's torch generator
    left where the last episode leaves it, as if it had driven them all itself.
    """
    import torch

    from .vec import GroupedSubprocVecEnv, split_evenly

    workers = model.get_env().unwrapped
    if not isinstance(workers, GroupedSubprocVecEnv) or len(workers.remotes) < 2:
        return validation_part(model, spec, range(spec.select_episodes))[0]
    parts = split_evenly(spec.select_episodes, len(workers.remotes))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "validating.zip"
        save_run_policy(model, path, spec=spec, venv=model.get_env())
        done = workers.run_in_workers(
            validation_part, [(str(path), asdict(spec), part) for part in parts]
        )
    torch.set_rng_state(done[-1][1])  # after the last episode, as in one process
    return float(np.mean([s for _, _, successes in done for s in successes]))


def validation_part(model, spec, episodes: range) -> tuple[float, Any, list[bool]]:
    """Validation episodes ``episodes`` (offsets from ``VALID_SEED0``) of ``model`` (or the
    path of its saved policy, with ``spec`` as a dict, in an env worker): their success rate,
    torch's generator state after the last, and each one's success."""
    import torch

    if isinstance(model, str):  # in a worker: the saved policy, one torch thread
        torch.set_num_threads(1)
        spec, policy = RunSpec.from_json(spec), load_policy(model)
    else:
        policy = run_policy(model, spec, model.get_env())
    summary, results = evaluate_model(
        policy,
        spec.env,
        len(episodes),
        spec.reward,
        seed0=VALID_SEED0 + episodes.start,
        deterministic=False,
        layout_split=spec.split("validation"),
        guide=spec.guide,
    )
    return summary["success_rate"], torch.get_rng_state(), [r.success for r in results]


def select_on_validation(
    candidates: dict[str, Any], spec: RunSpec, episodes: int | None = None
) -> dict[str, Any]:
    """The protocol's choice of a run's checkpoint, on validation episodes only.

    Each candidate (``{"model.zip": policy, "best_model.zip": policy}``) drives ``episodes``
    (default ``spec.select_episodes``) seeded validation episodes (seeds from ``VALID_SEED0``,
    the validation split for procedural layouts) with its deterministic policy, the headline
    mode; the highest success rate is
    chosen, the final model on a tie. A single candidate is scored too: the rate of the chosen
    checkpoint is what :func:`ship_best_model` compares runs by. The test episodes play no
    part: they score the chosen checkpoint once.

    Returns:
        ``{"chosen": <zip name>, "episodes": N, "validation_success": {<zip name>: rate}}``.
    """
    if list(candidates)[:1] != ["model.zip"]:
        raise ValueError(f"candidates must start with 'model.zip', got {list(candidates)}")
    episodes = spec.select_episodes if episodes is None else int(episodes)
    rates = {}
    for name, policy in candidates.items():
        summary, _ = evaluate_model(
            policy,
            spec.env,
            episodes,
            spec.reward,
            seed0=VALID_SEED0,
            deterministic=True,
            layout_split=spec.split("validation"),
            guide=spec.guide,
        )
        rates[name] = summary["success_rate"]
    chosen = max(rates, key=lambda k: (rates[k], k == "model.zip"))
    return {"chosen": chosen, "episodes": episodes, "validation_success": rates}


def write_episodes(path: Path, results: list) -> None:
    """Per-episode results as a CSV table (:func:`~.evaluate.results_table`), atomically."""
    with atomic_open(path, "w", newline="") as fh:
        rows = results_table(results)
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def train_run(
    spec: RunSpec, out: str | Path, resume: bool = False, progress_bar: bool = False, log=print
) -> dict[str, Any]:
    """Train (or resume) one run into ``out/<spec.name>/`` and evaluate it.

    1. Load the checkpoint (``resume=True``) or build a fresh model (and warm-start it).
    2. Train the remaining steps, logging the curve and checkpointing.
    3. Evaluate the final model and, if kept, the best validated one (:func:`_evaluate_all`),
       both through their observation pipeline on raw env observations.

    Files written: ``spec.json``, ``curve.csv``, ``model.zip`` with its card
    ``model.policy.json`` (and ``model.vecnormalize.json`` with ``normalize``), ``state.json``
    (checkpoint counters), ``eval.json`` (summary on the training layouts, or the test split,
    and, for the complex env, on 16 held-out layouts) and ``eval_episodes.csv``; with
    ``select_every`` also ``best_model.zip`` (and its card), ``best.json``, ``selection.csv`` and
    ``best_eval_episodes.csv``; ``eval.json``'s ``selection`` is the checkpoint chosen on
    ``select_episodes`` validation episodes (:func:`select_on_validation`); with
    ``bc_episodes`` ``bc.json``; with ``curriculum="success"`` ``curriculum.csv``; for SAC
    ``replay_buffer.npz``.

    Returns:
        The ``eval.json`` content (with ``timesteps`` and ``train_wall_s``).
    """
    import torch

    torch.set_num_threads(1)  # small MLPs: one thread is fastest, and runs can share a machine
    run_dir = Path(out) / spec.name
    run_dir.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(spec)
    model, progress = _start_or_resume(spec, run_dir, env, resume, log)
    atomic_write_text(run_dir / "spec.json", json.dumps(asdict(spec), indent=1))
    wall = _learn(model, spec, run_dir, progress, progress_bar)
    report: dict[str, Any] = {
        "run": spec.name,
        "timesteps": int(model.num_timesteps),
        "train_wall_s": round(wall, 1),
    }
    if spec.layouts == "procedural":
        report["eval_layouts"] = "test split"
    final_policy = run_policy(model, spec, env)
    summary, results = _evaluate_all(final_policy, spec, report, "")
    best_path = run_dir / "best_model.zip"
    candidates = {"model.zip": final_policy}
    if best_path.exists():
        report["best"] = json.loads((run_dir / "best.json").read_text())
        best_policy = load_policy(best_path)
        _, best_results = _evaluate_all(best_policy, spec, report, "best_")
        write_episodes(run_dir / "best_eval_episodes.csv", best_results)
        candidates["best_model.zip"] = best_policy
    report["selection"] = select_on_validation(candidates, spec)
    atomic_write_text(run_dir / "eval.json", json.dumps(report, indent=1))
    write_episodes(run_dir / "eval_episodes.csv", results)
    env.close()
    log(
        f"{spec.name}: {report['timesteps']} steps, {wall:.0f} s, eval success "
        f"{summary['success_rate']:.2f} collision {summary['collision_rate']:.2f} out of range "
        f"{summary['out_of_range_rate']:.2f} timeout {summary['timeout_rate']:.2f}"
    )
    return report


@dataclass(frozen=True)
class _Candidate:
    """A checkpoint of a finished run and the evaluation that ranks it."""

    run_dir: Path
    prefix: str  # "" for model.zip, "best_" for best_model.zip
    deterministic: bool
    success_rate: float

    @property
    def zip_path(self) -> Path:
        return self.run_dir / ("best_model.zip" if self.prefix else "model.zip")


def _best_candidate(
    results: Path, env: str, algo_prefix: str, reward: str | None = None
) -> _Candidate:
    """The validated checkpoint of the best run: among the finished ``env`` runs below
    ``results`` whose configuration starts with ``algo_prefix`` (and whose reward is ``reward``,
    when given) and that hold a validation choice (``eval.json``'s ``selection``,
    :func:`select_on_validation`), the one whose chosen checkpoint has the highest
    deterministic validation success; the first in name order wins a tie. The test episodes play
    no part in the choice.

    Raises:
        FileNotFoundError: No such run with a validation choice and its zip.
    """
    best: _Candidate | None = None
    for path in sorted(results.glob(f"{env}_*/eval.json")):
        spec = read_run_spec(path.parent / "spec.json")
        if not spec.config.startswith(algo_prefix):
            continue
        if reward is not None and spec.reward != reward:
            continue
        chosen, rate = _validated_choice(RunFile.read(path))
        if rate is None:
            continue
        cand = _Candidate(path.parent, "best_" if chosen == "best_model.zip" else "", True, rate)
        if cand.zip_path.exists() and rate > (best.success_rate if best else -1.0):
            best = cand
    if best is None:
        raise FileNotFoundError(
            f"no finished {env} {algo_prefix} run"
            + (f" with the {reward} reward" if reward else "")
            + f" and a validation choice (eval.json 'selection') in {results}"
        )
    return best


def _validated_choice(rep: RunFile) -> tuple[str | None, float | None]:
    """The checkpoint an ``eval.json`` chose on validation and its validation success, or
    ``(None, None)`` for a run without a choice (made before the selection existed)."""
    sel = rep.section("selection", default={})
    chosen = sel.choice("chosen", CHECKPOINTS, default=None)
    if chosen is None:
        return None, None
    rates = sel.section("validation_success", default={})
    return chosen, rates.number(chosen, 0.0, 1.0, default=None)


def _model_card(best, spec, rep, policy, env, check, check_episodes) -> dict[str, Any]:
    """The JSON card of a shipped model (:func:`ship_best_model` adds ``made_by``); ``rep`` is
    the run's ``eval.json``, a :class:`~.runfiles.RunFile` (its fields checked here)."""
    p = best.prefix
    summary = rep.summary(f"{p}eval", ("success_rate",))
    return {
        "run": best.run_dir.name,
        "checkpoint": best.zip_path.name,
        "env": env,
        "config": spec.config,
        "reward": spec.reward,
        "curriculum": spec.curriculum,
        "options": spec_options(spec),
        "timesteps": int(policy.model.num_timesteps),
        "run_timesteps": rep.integer("timesteps"),
        "train_wall_s": rep.number("train_wall_s", 0.0),
        "deterministic": best.deterministic,
        "validation_success": best.success_rate,
        "validation_episodes": rep.section("selection").integer("episodes", 1),
        "success_rate_100": summary["success_rate"],
        "eval": summary,
        "eval_stochastic": rep.value(f"{p}eval_stochastic", None),
        "eval_heldout_layouts": rep.value(f"{p}eval_heldout_layouts", None),
        "eval_heldout_layouts_stochastic": rep.value(f"{p}eval_heldout_layouts_stochastic", None),
        f"success_rate_{check_episodes}": check["success_rate"],
        "eval_seeds": f"{EVAL_SEED0}..{EVAL_SEED0 + 99}"
        + (" (test split layouts)" if spec.layouts == "procedural" else ""),
    }


def check_output_file(path: str | Path, option: str = "--out") -> Path:
    """``path`` as the name of a file to write, checked before any work: not empty (which
    would name the working directory), not an existing folder, and in a folder that can be
    written (:func:`~cso_tutorial.files.check_output_dir`, which creates it).

    Raises:
        ValueError: Naming ``option``.
    """
    if not str(path).strip():
        raise ValueError(f"{option}: an empty path; give a file name")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a folder; give a file name")
    check_output_dir(path.parent, option=f"{option} (its folder)")
    return path


def ship_best_model(
    results: str | Path,
    dest: str | Path,
    env: str = "complex",
    algo_prefix: str = "ppo",
    check_episodes: int = 20,
    reward: str | None = None,
) -> dict[str, Any]:
    """Copy the best finished run's model zip to ``dest`` with a JSON card beside it.

    1. Pick the run and checkpoint on validation only (:func:`_best_candidate`: the highest
       deterministic validation success of a run's validated checkpoint, among ``env`` runs
       whose configuration starts with ``algo_prefix`` and, when given, whose reward is
       ``reward``).
    2. Load it (:func:`~cso_tutorial.navigation.policy.load_policy`: nothing unpickled) and
       re-measure it on the first ``check_episodes`` evaluation seeds (the test split for
       procedural layouts).
    3. Copy it (with its policy card and normalisation file, renamed after ``dest``, when it
       has them: :func:`~cso_tutorial.navigation.policy.load_policy` then acts on raw
       observations) and write the card: the run, its steps, reward mode, options, its
       validation success, its deterministic test success on the 100 evaluation episodes (the
       headline) and the re-measured rate.

    Raises:
        FileNotFoundError: No finished run with a model zip below ``results``.
        ValueError: ``dest`` is empty or a folder, or its folder cannot be written
            (:func:`check_output_file`, checked before anything else); a run's ``spec.json`` or
            ``eval.json`` lacks a field or holds a bad one; the chosen zip holds a pickled entry
            :func:`load_model` refuses.
    """
    import shutil

    results, dest = Path(results), check_output_file(dest)
    best = _best_candidate(results, env, algo_prefix, reward)
    spec = read_run_spec(best.run_dir / "spec.json")
    rep = RunFile.read(best.run_dir / "eval.json")
    policy = load_policy(best.zip_path)
    check, _ = evaluate_model(
        policy,
        env,
        check_episodes,
        spec.reward,
        deterministic=best.deterministic,
        layout_split=spec.split("test"),
        guide=spec.guide,
    )
    with atomic_path(dest) as tmp:
        shutil.copyfile(best.zip_path, tmp)
    if best.zip_path.with_name(best.zip_path.stem + CARD_SUFFIX).exists():
        write_card(
            dest,
            normalisation=policy.normalisation,
            frame_stack=policy.frame_stack,
            observation=policy.observation,
        )
    card = _model_card(best, spec, rep, policy, env, check, check_episodes)
    card["made_by"] = f"python -m cso_tutorial nav-ship-model --results {results} --out {dest}" + (
        f" --reward {reward}" if reward else ""
    )
    atomic_write_text(dest.with_suffix(".json"), json.dumps(card, indent=1))
    return card


def spec_options(spec: RunSpec) -> dict[str, Any]:
    """The options of ``spec`` that differ from a default :class:`RunSpec` (its ``env`` and
    ``config``), for a model card."""
    default = asdict(RunSpec(env=spec.env, config=spec.config))
    keys = ("layouts", "episodes_per_layout", "shaping_weight", "shaping_anneal_steps")
    keys += ("shaping_gamma",)
    keys += ("prev_action", "goal_bearing", "lidar", "guide", "frame_stack", "normalize")
    keys += ("bc_episodes", "bc_epochs", "bc_expert", "dagger_rounds", "batched_env")
    keys += ("update_threads",)
    return {k: v for k, v in asdict(spec).items() if k in keys and v != default[k]}
