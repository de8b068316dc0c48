"""One run of the navigation study, :class:`RunSpec`: its fields, their checks, its name.

A run is (env, reward mode, configuration of :mod:`~.algos`, seed) and its options, every one
off by default (a run with all of them off is the study as it was, bit for bit, and keeps its
name). Each field's docstring is its documentation and the help of its ``study`` flag
(:mod:`cso_tutorial.commands.study`); :meth:`RunSpec.__post_init__` checks them all, so a
``spec.json`` read back (:func:`read_run_spec`) is checked as a command line is.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from . import ENV_IDS
from .algos import ALGO_CONFIGS
from .guide import check_guide
from .layouts import LAYOUT_SPLITS
from .observations import GOAL_BEARINGS, LIDAR_SCALES, ObservationOptions
from .runfiles import RunFile
from .warmstart import EXPERTS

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
REWARDS = ("sparse", "shaped")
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
    """One training run (each field's documentation is the docstring under it).

    Raises:
        ValueError: A field outside its values (the message names it and what it allows).
    """

    env: str
    """``simple`` or ``complex``"""
    config: str
    """a configuration of :data:`~.algos.ALGO_CONFIGS`"""
    reward: str = "sparse"
    """the envs' reward mode, ``sparse`` or ``shaped``"""
    seed: int = 0
    """seed of the model and of the training envs"""
    timesteps: int = 100_000
    """steps per run (all training envs together)"""
    n_envs: int = 2
    """training envs, 1 to 64 (8-16 raise the steps per second)"""
    curriculum: bool | str = False
    """complex env: goals 1-3 m, then 1-6 m, then 1-10 m (:data:`CURRICULUM`); alone (True, or
    ``steps``, stored as True): after a third and two thirds of the steps; ``success``: one level
    up at a success rate of 0.9 (:data:`SUCCESS_UP`) over the last 100 (:data:`SUCCESS_WINDOW`)
    training episodes, down at 0.5 (:data:`SUCCESS_DOWN`)"""
    eval_episodes: int = 100
    """fixed seeded evaluation episodes after training"""
    log_every: int = 5_000
    """steps per curve row"""
    checkpoint_every: int = 50_000
    """steps between checkpoints"""
    select_every: int = 0
    """steps between validations that keep ``best_model.zip`` (0: off): the current policy
    drives ``select_episodes`` validation episodes (sampled actions, seeds from
    :data:`VALID_SEED0`, disjoint from the test seeds; split among the env workers, with the same
    results, :func:`~.run_eval.validate_model`); the best is evaluated beside the final model"""
    select_episodes: int = 50
    """validation episodes per selection"""
    layouts: str = "fixed"
    """complex env: ``fixed`` pool of 16 layouts (a held-out pool for evaluation), or
    ``procedural``: a new layout of the training split every episode, validation and test splits
    for selection and evaluation"""
    episodes_per_layout: int = 1
    """procedural layouts: training episodes per layout (amortises ~20 ms per layout)"""
    shaping_weight: float = 0.0
    """potential-based shaping (geodesic distance, Ng et al. 1999) on the sparse reward (0: off)"""
    shaping_anneal_steps: int | None = None
    """run steps (all envs together) over which the shaping weight falls linearly to 0 (none:
    a constant weight)"""
    shaping_gamma: float | None = None
    """discount of the shaping term (none: the agent's, potential-based for the discounted task;
    1: pure progress ``Phi(s') - Phi(s)``, whose sum telescopes to ``Phi(s_T) - Phi(s_0)``: no
    bonus for staying far from the goal)"""
    prev_action: bool = False
    """append the previous action to the observation"""
    goal_bearing: str = "angle"
    """goal bearing as the paper's theta/pi or as (cos, sin), continuous behind the robot"""
    lidar: str = "linear"
    """complex env: lidar entries as the paper's range/10 or as ln(range), which spreads the near
    ranges that decide collisions"""
    guide: str = "none"
    """complex env: ``map`` (or ``map_route``) puts in the goal's place the waypoint that Fast
    Marching plans on the robot's own lidar map (unseen space free): a global planner for the
    local policy (:class:`~cso_tutorial.navigation.guide.MapGuide`), replanning on new marks (or
    on new marks near its route); every env of the run gets it, training, validation and test"""
    frame_stack: int = 1
    """observations stacked (VecFrameStack), 1-8 (1: none)"""
    normalize: bool = False
    """VecNormalize the observations, not the reward, over the stack (statistics saved as JSON
    beside each model)"""
    bc_episodes: int = 0
    """behaviour-cloning warm start: expert episodes to fit the policy to, and the student's
    episodes of each DAgger round (0: off)"""
    bc_epochs: int = 10
    """epochs of the warm start's fit (of each round's fit)"""
    bc_expert: str = "gap"
    """the warm start's expert: the gap follower, or the privileged geodesic teacher
    (:class:`~cso_tutorial.navigation.baseline.GeodesicExpert`, which plans on the map; complex
    env)"""
    dagger_rounds: int = 0
    """DAgger rounds after the first fit: the student drives ``bc_episodes`` episodes, the
    expert labels them, the student is refitted on all labels (0: off)"""
    env_workers: int = 1
    """processes that step the training envs, each a slice in sequence (1: all in the training
    process, ``DummyVecEnv``; more: :class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv`);
    the transitions do not depend on it, nor the run's name"""
    batched_env: bool = False
    """complex env: step the physics and lidar of all training envs of a process in one numpy
    pass (:class:`~cso_tutorial.navigation.vec.BatchedNavVecEnv`; evaluation envs never are),
    equal to pymunk's to rounding until a contact ends the episode: not bit for bit, so part of
    the run's name (``batchenv``)"""
    update_threads: int = 1
    """torch threads of the gradient updates, 1-4 (the rollouts use one; the env workers wait
    during updates, so 2 uses a two-core machine's second core); the weights are the same only
    to rounding, so it is part of the run's name (``upd2``)"""
    extra: dict[str, Any] = field(default_factory=dict)
    """keyword arguments for the SB3 algorithm, over the configuration's"""

    def __post_init__(self) -> None:
        if self.env not in ENVS:
            raise ValueError(f"env must be one of {ENVS}, got {self.env!r}")
        if self.config not in ALGO_CONFIGS:
            raise ValueError(f"config must be one of {tuple(ALGO_CONFIGS)}, got {self.config!r}")
        if self.reward not in REWARDS:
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
