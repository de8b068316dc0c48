"""A decision-level model of an exploration episode: the env's decisions, copyable, no physics.

:class:`DecisionModel` takes the state of a live :class:`~.env.ExplorationEnv` after ``reset``
or ``step`` (occupancy grid, robot pose, trajectory, path nodes, blacklist, step counters, the
current decision, the plan and the regime's range sensor) and executes global decisions on the
ground-truth floor plan the way the env does. It is an ``ExplorationEnv`` whose pymunk world is
replaced by a :class:`KinematicWorld`, so every other part of a global step is the env's own
code, whatever the regime:

* :meth:`~.env.ExplorationEnv.step` itself: the goal row, ``K`` local steps of the FMM local
  policy (:class:`~cso_tutorial.planning.local_policy.LocalPolicy`: its distance-to-goal field,
  short-term targets, pure-pursuit arcs within ``v_max`` and ``w_max`` (at most 0.25 m and
  0.25 rad per local step), safety checks against the known obstacles, stuck detection and
  replans), the depth regime's look-around, the blacklist, the reward and the episode end;
* one scan of the env's own sensor (the regime's :class:`~cso_tutorial.world.lidar.Lidar`:
  spec and mount offset) per local step, ray-cast on the ground truth, and one map update;
* the decision state (:meth:`~.env.ExplorationEnv._decide`: frontiers, entropy, geodesic
  distances, the valid-distance mask) and the info dict the greedy policies read
  (``action_mask``, ``frontier_distance_m``, ``frontier_info``, ``frontier_size_m``, ...).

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

The model never changes the env it was built from: the grid, the lists and the local policy
are copied, the generator is copied, and the decision's distance field is re-wrapped so that
its cache is not filled in the env's object.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..mapping.occupancy import KNOWN_THRESHOLD
from ..planning.fmm import traversable_map
from ..planning.local_policy import footprint_perimeter_cells
from ..world.floorplan import FloorPlan
from ..world.lidar import Lidar, LidarScan, RayCaster
from ..world.robots import RobotSpec
from ..world.sim import StepResult, wrap_angle
from .env import Decision, ExplorationEnv

#: Largest motion of any footprint point between two poses checked against the ground truth
#: during a local step, metres (the pymunk world's substep).
MAX_SUBSTEP_M = 0.02


class KinematicWorld:
    """A stand-in for :class:`~cso_tutorial.world.World`: diff-drive motion without contacts,
    and ground-truth scans.

    The motion is the pymunk world's integration without its contact solver: each local step is
    split into the same substeps (no point of the robot moves more than 2 cm in one), and each
    substep moves the centre along the heading at the substep's start and then turns (pymunk's
    explicit position update with the velocity set from the current angle), on the same
    unwrapped angle as the pymunk body (``angle``; ``pose`` holds it wrapped). The robot stops at
    the last substep before its footprint would touch a solid cell or a circle of the plan,
    where pymunk's contacts would let it slide along; the local policy never drives into known
    obstacles, so that only happens with obstacles not mapped yet, and rarely.

    Args:
        plan: The ground truth: its solid cells and circles stop the robot, its boxes and
            circles are what the sensor sees.
        robot: Footprint and speed limits.
        lidar: The range sensor with its mount offset (the env's ``world.lidar``: a 360-degree
            lidar or a narrow depth-camera fan, any :class:`~cso_tutorial.world.LidarSpec`).
        dt: Seconds per :meth:`step`.
        pose: Start pose ``(x, y, theta)``, metres and radians.
        caster: A ray caster of ``plan`` to share (built from the plan if None).
        angle: The unwrapped heading, radians (the pymunk body's ``angle``; default
            ``pose[2]``).
    """

    def __init__(
        self,
        plan: FloorPlan,
        robot: RobotSpec,
        lidar: Lidar,
        dt: float,
        pose: tuple[float, float, float],
        caster: RayCaster | None = None,
        angle: float | None = None,
    ) -> None:
        if not dt > 0:
            raise ValueError(f"KinematicWorld.dt must be > 0 seconds, got {dt}")
        if len(pose) != 3 or not all(math.isfinite(float(p)) for p in pose):
            raise ValueError(f"KinematicWorld.pose must be 3 finite numbers, got {pose!r}")
        self.plan, self.robot, self.dt, self.lidar = plan, robot, float(dt), lidar
        self.caster = caster if caster is not None else RayCaster(plan.boxes, plan.circles)
        self.x, self.y = float(pose[0]), float(pose[1])
        self.angle = float(pose[2]) if angle is None else float(angle)
        reach = max(robot.v_max * dt, robot.w_max * dt * robot.radius)
        self.substeps = max(1, math.ceil(reach / MAX_SUBSTEP_M))

    @property
    def pose(self) -> tuple[float, float, float]:
        """Robot pose ``(x, y, theta)``: metres, radians in ``[-pi, pi)``."""
        return (self.x, self.y, float(wrap_angle(self.angle)))

    @pose.setter
    def pose(self, pose: tuple[float, float, float]) -> None:
        self.x, self.y, self.angle = float(pose[0]), float(pose[1]), float(pose[2])

    def clip_command(self, v: float, w: float) -> tuple[float, float]:
        """``(v, w)`` clipped to the robot's limits (m/s, rad/s), as the pymunk world does."""
        r = self.robot
        return (min(max(float(v), r.v_min), r.v_max), min(max(float(w), -r.w_max), r.w_max))

    def step(self, v: float, w: float) -> StepResult:
        """Drive ``(v, w)`` (m/s, rad/s; clipped to the robot's limits) for ``dt`` seconds,
        stopping at the last substep before the footprint would touch the ground truth
        (``collided`` then)."""
        v, w = self.clip_command(v, w)
        n = self.substeps
        h = self.dt / n
        x, y, a = self.x, self.y, self.angle
        poses = np.empty((n, 3))
        for k in range(n):
            x, y, a = x + v * math.cos(a) * h, y + v * math.sin(a) * h, a + w * h
            poses[k] = x, y, a
        hit = self.hits(poses)
        done = int(np.argmax(hit)) if hit.any() else n
        if done:
            self.x, self.y, self.angle = (float(c) for c in poses[done - 1])
        return StepResult(self.pose, done < n, abs(v) * h * done)

    def hits(self, poses: np.ndarray) -> np.ndarray:
        """``(P,)`` bool: the footprint at each pose ``(P, 3)`` overlaps a solid cell of the plan
        (its perimeter sampled every half cell), leaves the grid, or overlaps a circle."""
        plan, robot = self.plan, self.robot
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        hl, hw = 0.5 * robot.length, 0.5 * robot.width
        i, j = footprint_perimeter_cells(poses, plan.resolution, plan.origin, robot)
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        h, w = plan.shape
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        solid = plan.solid[np.clip(i, 0, h - 1), np.clip(j, 0, w - 1)]
        hit = (~inside | solid).any(axis=1)
        circles = plan.circles
        if len(circles):
            # Signed distance from each circle centre to the rectangle, in each pose's frame.
            dx = circles[None, :, 0] - poses[:, 0:1]
            dy = circles[None, :, 1] - poses[:, 1:2]
            qx = np.abs(c * dx + s * dy) - hl
            qy = np.abs(-s * dx + c * dy) - hw
            outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
            signed = outside + np.minimum(np.maximum(qx, qy), 0.0)
            hit |= (signed < circles[None, :, 2]).any(axis=1)
        return hit

    def scan(self, rng: np.random.Generator | None = None) -> LidarScan:
        """One scan from the current pose (the spec's noise drawn from ``rng`` if given)."""
        return self.lidar.scan(self.caster, self.pose, rng)


class DecisionModel(ExplorationEnv):
    """An exploration episode advanced one global decision at a time, without physics.

    Build it with :meth:`from_env` from a live env after ``reset`` or ``step``; then
    :meth:`step` (a frontier row; the env's ``step``, returning ``(obs, reward, terminated,
    truncated, info)``), :meth:`obs` and :meth:`info` (what the global policies read),
    :meth:`coverage`, :attr:`steps`, :attr:`done`, and :meth:`copy` for lookahead branches.
    Every attribute of the env is there (``config``, ``plan``, ``grid``, ``world``,
    ``decision``, ``trajectory``, ``path_nodes``, ``blacklist``, ``max_steps``, ...).

    Attributes:
        world: The :class:`KinematicWorld` (the robot pose is ``world.pose``).
        refresh_every: Local steps between two traversable maps of the drive (1: every local
            step, exactly as the env).
    """

    def __init__(self, *args, **kwargs) -> None:
        raise TypeError("build a DecisionModel with DecisionModel.from_env(env)")

    @classmethod
    def from_env(
        cls,
        env: ExplorationEnv,
        *,
        rng: np.random.Generator | None = None,
        refresh_every: int | None = None,
        full_observation: bool = False,
    ) -> DecisionModel:
        """A model of ``env``'s current state, on ``env.plan`` (the ground truth).

        Args:
            env: A reset exploration env (or another model); it is never modified.
            rng: Generator of the sensor noise; None: noise-free scans (whatever the env's
                ``lidar_noise``).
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
        model = cls.__new__(cls)
        # Every attribute the env's methods read, those added to the env later included; the
        # mutable ones are replaced below by copies.
        model.__dict__.update(env.__dict__)
        plan, cfg = env.plan, env.config
        caster = env.world.caster if getattr(env.world, "plan", None) is plan else None
        body = getattr(env.world, "body", None)  # the pymunk body, for its unwrapped angle
        angle = float(body.angle) if body is not None else getattr(env.world, "angle", None)
        model.world = KinematicWorld(
            plan, cfg.robot, _sensor(env), cfg.dt, env.world.pose, caster, angle
        )
        model.render_mode = None
        model.refresh_every = int(every)
        model.full_observation = bool(full_observation)
        model._reachable_cells = float(np.count_nonzero(plan.reachable))
        model._scan_rng = rng
        model._map_ms = 0.0
        model._trav = None
        model._own_copies(env)
        return model

    def copy(self) -> DecisionModel:
        """An independent branch of this model (the plan, the ray caster, the config and the
        current decision shared: the model never modifies them)."""
        other = copy.copy(self)
        other.world = copy.copy(self.world)
        other._own_copies(self)
        return other

    def _own_copies(self, source) -> None:
        """Replace the state a drive mutates by copies of ``source``'s."""
        self.grid = source.grid.copy()
        self.local = copy.copy(source.local)
        self.trajectory = list(source.trajectory)
        self.path_nodes = list(source.path_nodes)
        self.blacklist = list(source.blacklist)
        self.decision = _private(source.decision)
        if "_np_random" in source.__dict__:
            self._np_random = copy.deepcopy(source.__dict__["_np_random"])
        if isinstance(self._scan_rng, np.random.Generator) and source is not self:
            self._scan_rng = copy.deepcopy(self._scan_rng)

    def reset(self, *, seed=None, options=None):
        raise ValueError("DecisionModel cannot be reset: reset the env and build a new model")

    def render(self):
        return None

    # -------------------------------------------------------------------------- queries
    def coverage(self) -> float:
        """Explored and explorable over explorable, in [0, 1] (``ExplorationEnv.coverage``,
        with the explorable count cached)."""
        known = np.abs(self.grid.log_odds) > KNOWN_THRESHOLD
        return float(np.count_nonzero(known & self.plan.reachable)) / self._reachable_cells

    def info(self) -> dict:
        """The env's info dict for the current decision (``action_mask``,
        ``frontier_distance_m``, ``frontier_info``, ``frontier_size_m``, ``frontier_xy``,
        ``n_frontiers``, ``coverage``, ``explored_m2``, ``path_m``, ``steps``,
        ``global_steps``, ``planning_ms``; ``map_ms`` is 0)."""
        return self._info()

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

    # -------------------------------------------------------- the env's hooks, replaced
    def _observation(self) -> dict[str, np.ndarray]:
        if self.full_observation:
            return super()._observation()
        return self.obs()

    def _local_traversable(self, k: int, occupied: np.ndarray) -> np.ndarray:
        """The env's traversable map of local step ``k``: the decision's, rebuilt from the
        newest grid every ``refresh_every`` local steps (the env: every local step)."""
        if k == 0 or self._trav is None:
            self._trav = self.decision.traversable
        if k > 0 and k % self.refresh_every == 0:
            g = self.grid
            self._trav = traversable_map(g.free, occupied, self.inflation_m, self.plan.resolution)
        return self._trav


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
        if not isinstance(env, ExplorationEnv) or isinstance(env, DecisionModel):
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


def _sensor(env: ExplorationEnv) -> Lidar:
    """The env's range sensor (spec and mount), as a fresh :class:`Lidar`."""
    lidar = getattr(env.world, "lidar", None)
    if lidar is not None:
        return Lidar(lidar.spec, lidar.offset)
    cfg = env.config
    spec = getattr(cfg, "range_sensor", cfg.lidar)
    return Lidar(spec, getattr(cfg, "sensor_offset_m", cfg.robot.lidar_offset))


def _private(decision: Decision) -> Decision:
    """A shallow copy of ``decision`` whose distance field has its own cache (reading the
    full field must not fill the cache of the env's object)."""
    other = copy.copy(decision)
    other.distance_field = copy.copy(decision.distance_field)
    return other


__all__ = ["MAX_SUBSTEP_M", "DecisionModel", "KinematicWorld", "ModelRolloutEnv"]
