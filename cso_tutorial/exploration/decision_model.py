"""A decision-level model of an exploration episode: the env's decisions, copyable, no physics.

:class:`DecisionModel` takes the state of a live :class:`~.env.ExplorationEnv` after ``reset``
or ``step`` and executes global decisions on the ground-truth floor plan the way the env does.
It is built by composition, of exactly these pieces:

* a copy of the env's :class:`~.state.EpisodeState` (:meth:`~.state.EpisodeState.copy`: the
  occupancy grid, the local policy, the current decision, the counters, the trajectory, the path
  nodes and the blacklist), so a field added to the state is copied by decision, and nothing
  else of the env (its generator, its render mode, whatever else it holds) reaches the model;
* the env's config and plan (shared: the model never modifies them);
* its own :class:`~cso_tutorial.world.kinematic.KinematicWorld` at the env robot's pose, with
  the env's own sensor (the regime's :class:`~cso_tutorial.world.lidar.Lidar`: spec and mount
  offset), ray-cast on the ground truth;
* an :class:`~.drive.Explorer` over them: the env's own global step, whatever the regime: the
  goal row, ``K`` local steps of the FMM local policy
  (:class:`~cso_tutorial.planning.local_policy.LocalPolicy`: its distance-to-goal field,
  short-term targets, pure-pursuit arcs within ``v_max`` and ``w_max``, safety checks against the
  known obstacles, stuck detection and replans), one scan and one map update per local step, the
  depth regime's look-around, the blacklist, the reward, the next decision (frontiers, entropy,
  geodesic distances, the valid-distance mask) and the episode end; and the env's info dict
  (:mod:`.outputs`) for what the greedy policies read.

What the model changes:

* **no physics**: :class:`KinematicWorld` integrates each command as the pymunk world does
  (same substeps, same explicit update, same unwrapped angle: the robot positions agree to
  1e-14 m) but has no contact solver: it stops the robot at the last substep before its
  footprint would touch a solid cell or a circle of the plan, where pymunk would let it slide
  along; the local policy never drives into known obstacles, so contacts only happen with
  obstacles not mapped yet, and rarely;
* **a traversable map every** ``refresh_every`` **local steps** (default: the local policy's
  ``replan_every``, 5) instead of every local step (the local policy's targets and safety
  read it; its field is recomputed at the replans anyway). With ``refresh_every=1`` the model
  replays the env's episodes exactly (same local steps, same coverage curve);
* **no observation graph or critic channels**: :meth:`obs` is ``{"action_mask"}`` (what the
  heuristic policies read), unless ``full_observation`` is set;
* **noise-free scans** unless a generator is passed (``rng``).

Unlike the pymunk world (a ``pymunk.Space`` can be neither copied nor pickled), a model copies
in half a millisecond (:meth:`DecisionModel.copy`): that is what lookahead needs. Its speed is
the env's minus the physics and most traversable maps, about 25 % more decisions per second
(``benchmarks/bench_oracle.py`` measures the agreement with the pymunk env, Greedy-Info's steps
to 90 % on validation scenes, and the decisions per second).

The model never changes the env it was built from: the state is copied (the decision's distance
field re-wrapped so that its cache is not filled in the env's object), and the generator passed
as ``rng`` is copied.
"""

from __future__ import annotations

import copy

import numpy as np

from ..world.kinematic import MAX_SUBSTEP_M, KinematicWorld
from . import outputs
from .drive import Explorer
from .env import ExplorationEnv
from .robot import sensor_of
from .state import StateViews, state_view


class DecisionModel(StateViews):
    """An exploration episode advanced one global decision at a time, without physics.

    Build it with :meth:`from_env` from a live env after ``reset`` or ``step``; then
    :meth:`step` (a frontier row; the env's global step, returning ``(obs, reward, terminated,
    truncated, info)``), :meth:`obs` and :meth:`info` (what the global policies read),
    :meth:`coverage`, :attr:`steps`, :attr:`done`, and :meth:`copy` for lookahead branches.
    The episode state's fields read as on the env (``grid``, ``decision``, ``trajectory``,
    ``path_nodes``, ``blacklist``, ``steps``, ``global_steps``, ``path_m``, ``max_steps``,
    ...), and so do ``config``, ``plan`` and ``world``.

    Attributes:
        explorer: The :class:`~.drive.Explorer` that runs the global steps (its ``state``, a
            copy of the env's, and its ``world``, the :class:`KinematicWorld`).
        full_observation: :meth:`step` returns the env's whole observation.
    """

    def __init__(self, *args, **kwargs) -> None:
        raise TypeError("build a DecisionModel with DecisionModel.from_env(env)")

    @classmethod
    def from_env(
        cls,
        env: ExplorationEnv | DecisionModel,
        *,
        rng: np.random.Generator | None = None,
        refresh_every: int | None = None,
        full_observation: bool = False,
    ) -> DecisionModel:
        """A model of ``env``'s current state, on ``env.plan`` (the ground truth).

        Args:
            env: A reset exploration env (or another model); it is never modified.
            rng: Generator of the sensor noise (copied); None: noise-free scans (whatever the
                env's ``lidar_noise``).
            refresh_every: Local steps between two traversable maps during a drive (default
                ``config.replan_every``; 1 is the env's every-step map).
            full_observation: :meth:`step` returns the env's whole observation (graph, and
                critic channels if ``config.map_channels``) instead of :meth:`obs`.

        Raises:
            ValueError: the env has not been reset, or ``refresh_every`` is not >= 1.
        """
        if getattr(env, "decision", None) is None or getattr(env, "world", None) is None:
            raise ValueError("DecisionModel.from_env needs an env after reset")
        every = env.config.replan_every if refresh_every is None else refresh_every
        if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
            raise ValueError(
                f"DecisionModel.from_env: refresh_every must be an integer >= 1, got {every!r}"
            )
        plan, cfg, source = env.plan, env.config, env.world
        caster = source.caster if getattr(source, "plan", None) is plan else None
        body = getattr(source, "body", None)  # the pymunk body, for its unwrapped angle
        angle = float(body.angle) if body is not None else getattr(source, "angle", None)
        world = KinematicWorld(
            plan, cfg.robot, sensor_of(source, cfg), cfg.dt, source.pose, caster, angle
        )
        explorer = Explorer(
            cfg,
            plan,
            world,
            env.state.copy(),
            _own_rng(rng),
            int(every),
            float(np.count_nonzero(plan.reachable)),
        )
        return cls._of(explorer, bool(full_observation))

    @classmethod
    def _of(cls, explorer: Explorer, full_observation: bool) -> DecisionModel:
        model = cls.__new__(cls)
        model.explorer = explorer
        model.full_observation = full_observation
        model._map_ms = 0.0
        return model

    def copy(self) -> DecisionModel:
        """An independent branch of this model (the plan, the ray caster, the config and the
        arrays of the current decision shared: the model never modifies them)."""
        ex = self.explorer
        branch = Explorer(
            ex.config,
            ex.plan,
            copy.copy(ex.world),
            ex.state.copy(),
            _own_rng(ex.scan_rng),
            ex.refresh_every,
            ex.reachable_cells,
        )
        other = self._of(branch, self.full_observation)
        other._map_ms = self._map_ms
        return other

    def reset(self, *, seed=None, options=None):
        raise ValueError("DecisionModel cannot be reset: reset the env and build a new model")

    def render(self):
        return None

    # ---------------------------------------------------------------- what it holds
    @property
    def config(self):
        """The env's :class:`~.config.ExplorationConfig`."""
        return self.explorer.config

    @property
    def plan(self):
        """The ground-truth floor plan."""
        return self.explorer.plan

    @property
    def world(self) -> KinematicWorld:
        """The :class:`KinematicWorld` (the robot pose is ``world.pose``)."""
        return self.explorer.world

    @property
    def state(self):
        """The model's :class:`~.state.EpisodeState` (a copy of the env's, advanced)."""
        return self.explorer.state

    @property
    def refresh_every(self) -> int:
        """Local steps between two traversable maps of the drive (1: every local step, exactly
        as the env)."""
        return self.explorer.refresh_every

    decision = state_view("decision")

    # -------------------------------------------------------------------------- queries
    def coverage(self) -> float:
        """Explored and explorable over explorable, in [0, 1] (``ExplorationEnv.coverage``,
        with the explorable count cached)."""
        return self.explorer.coverage()

    def action_masks(self) -> np.ndarray:
        """``(F_MAX,)`` bool, the valid frontier rows."""
        return outputs.action_mask(self.decision)

    def info(self) -> dict:
        """The env's info dict for the current decision (``action_mask``,
        ``frontier_distance_m``, ``frontier_info``, ``frontier_size_m``, ``frontier_xy``,
        ``n_frontiers``, ``coverage``, ``explored_m2``, ``path_m``, ``steps``,
        ``global_steps``, ``planning_ms``; ``map_ms`` is 0)."""
        return outputs.info(self.explorer, self._map_ms)

    def obs(self) -> dict[str, np.ndarray]:
        """What the heuristic global policies read of the observation: ``{"action_mask"}``
        (``(F_MAX,)`` int8)."""
        return {"action_mask": self.action_masks().astype(np.int8)}

    @property
    def done(self) -> bool:
        """The episode is over: the coverage goal is reached, no frontier is valid, or the
        local-step budget is used up."""
        return bool(
            self.coverage() >= self.config.coverage_goal
            or not self.decision.valid.any()
            or self.steps >= self.max_steps
        )

    # ---------------------------------------------------------------------- global step
    def step(self, action):
        """One global step, the env's (:meth:`Explorer.step <.drive.Explorer.step>`): drive to
        frontier row ``action``; ``(obs, reward, terminated, truncated, info)``."""
        return self.explorer.step(action, self._observation, self.info)

    def _observation(self) -> dict[str, np.ndarray]:
        if not self.full_observation:
            return self.obs()
        obs, self._map_ms = outputs.observation(self.explorer)
        return obs


class ModelRolloutEnv:
    """An exploration env for training rollouts whose episodes run in a :class:`DecisionModel`.

    ``reset`` resets the pymunk env (the start pose, the first scan and decision, exactly as an
    episode of the env begins) and builds a model of it with the full observation; ``step`` is the
    model's, so every later decision runs without physics (and with a traversable map every
    ``refresh_every`` local steps). Evaluation stays in the pymunk env; this is only a faster
    source of experience (ARiADNE's training env goes further and teleports the robot).

    Args:
        env: The pymunk :class:`~.env.ExplorationEnv` that starts each episode.
        refresh_every: Passed to :meth:`DecisionModel.from_env`.
    """

    def __init__(self, env: ExplorationEnv, refresh_every: int | None = None) -> None:
        if not isinstance(env, ExplorationEnv):
            raise ValueError(f"ModelRolloutEnv needs an ExplorationEnv, got {type(env).__name__}")
        self.env = env
        self.refresh_every = refresh_every
        self.model: DecisionModel | None = None

    @property
    def config(self):
        return self.env.config

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.model = DecisionModel.from_env(
            self.env, refresh_every=self.refresh_every, full_observation=True
        )
        return obs, info

    def step(self, action):
        if self.model is None:
            raise ValueError("ModelRolloutEnv.step called before reset")
        return self.model.step(action)


def _own_rng(rng):
    """A copy of a generator ``rng`` (the model draws its noise from its own); anything else
    as it is."""
    return copy.deepcopy(rng) if isinstance(rng, np.random.Generator) else rng


__all__ = ["MAX_SUBSTEP_M", "DecisionModel", "KinematicWorld", "ModelRolloutEnv"]
