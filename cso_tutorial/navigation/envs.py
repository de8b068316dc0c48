"""Short-range navigation environments of the short-range paper on the pymunk world, gym style.

One base class, :class:`ShortRangeNavBase`, holds what both tasks share: the action, the step
(drive, sense, judge the outcome, reward) and the reset (sample an episode, place the robot).
Two thin subclasses fill in its hooks (the world, the episode sampler, the observation, the
out-of-range rule):

* ``cso_tutorial/ShortRangeNav-v0`` (:class:`ShortRangeNavEnv`): the paper's standard task in
  generated hospital layouts (:mod:`cso_tutorial.navigation.hospital`): goal polar coordinates
  plus 61 lidar ranges.
* ``cso_tutorial/ShortRangeNavSimple-v0`` (:class:`ShortRangeNavSimpleEnv`): the paper's
  simplified task (section III.C.2): an empty room, the goal about 3 m away (our reading: the
  paper says "3 meters away from the obstacle"), only the goal in the observation.

How an episode ends is an :class:`Outcome`, reported in ``info["outcome"]`` beside the boolean keys
the evaluator reads (``success``, ``collision``, ``out_of_range``).

Speed: the layouts are a fixed pool generated lazily (once per process, cached) and each env keeps
one :class:`~cso_tutorial.world.World` per layout, so ``reset`` only samples poses and moves the
robot. ``benchmarks/bench_nav.py`` prints steps per second.

Opt-in options, off by default (today's behaviour, bit for bit):

* ``layout_split="train"`` (or ``"validation"``, ``"test"``): procedural layouts from the
  disjoint seed ranges of :mod:`~cso_tutorial.navigation.layouts` instead of the fixed pool, which
  a policy can memorise; generated when an episode first needs them, a few kept per env.
* ``shaping_weight > 0``: potential-based shaping of the sparse reward with minus the geodesic
  distance to the goal (:mod:`~cso_tutorial.navigation.shaping`), optionally annealed to zero.
* ``guide="map"`` or ``"map_route"`` (complex env): the observation's goal distance and bearing
  are those of a waypoint that Fast Marching plans on the robot's own lidar map
  (:mod:`~cso_tutorial.navigation.guide`), the global planner in front of the paper's local one;
  ``"map_route"`` replans only when a new mark lies near the planned route (a third of the plans).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass
from enum import Enum
from functools import lru_cache
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..world.floorplan import OCCUPIED, FloorPlan
from ..world.robots import PIONEER_3AT, PIONEER_LIDAR
from ..world.sim import World
from .guide import GUIDE_SETTINGS, MapGuide, check_guide
from .hospital import (
    PASS_CLEARANCE,
    SIZE_X,
    SIZE_Y,
    NavMasks,
    generate_hospital,
    geodesic_from,
    nav_masks,
)
from .layouts import check_split, split_layout_seed, split_size
from .shaping import EuclideanPotential, GeodesicPotential, PotentialShaping

#: Any beam shorter than this (metres) is a collision (the short-range paper, section III.A).
COLLISION_RANGE = 0.25
#: The goal is reached when the robot centre is closer than this (metres).
GOAL_RADIUS = 0.40
#: Goal distance r is reported up to this (metres), the paper's observation bound.
R_MAX = 60.0
#: The farthest apart a start and a goal can be: the diagonal of the largest hospital layout
#: (metres); a ``goal_distance`` beyond it could never be drawn.
MAX_GOAL_DISTANCE = math.hypot(SIZE_X[1], SIZE_Y[1])
#: Normalisation of the goal distance: observation = r / R_SCALE, in [0, R_MAX / R_SCALE].
R_SCALE = 10.0
#: Seconds per step: at v_max = 1 m/s the robot moves at most 0.1 m per step.
DT = 0.1
REWARD_MODES = ("sparse", "shaped")
#: Shaped reward per metre of progress toward the goal.
PROGRESS_WEIGHT = 0.1


class Outcome(Enum):
    """How a step leaves the episode: still running, or one of the four ways it ends.

    ``SUCCESS``, ``COLLISION`` and ``OUT_OF_RANGE`` terminate the episode; ``TIMEOUT`` truncates
    it (the step limit). A collision takes precedence over reaching the goal in the same step.
    """

    RUNNING = "running"
    SUCCESS = "success"
    COLLISION = "collision"
    OUT_OF_RANGE = "out_of_range"
    TIMEOUT = "timeout"

    @property
    def terminated(self) -> bool:
        """True for the outcomes that end the task itself (gymnasium's ``terminated``)."""
        return self in (Outcome.SUCCESS, Outcome.COLLISION, Outcome.OUT_OF_RANGE)

    @property
    def truncated(self) -> bool:
        """True when the step limit cut the episode short (gymnasium's ``truncated``)."""
        return self is Outcome.TIMEOUT


@dataclass(frozen=True, eq=False)
class Episode:
    """What an episode sampler draws; the robot already stands at ``pose`` in its world.

    Attributes:
        layout: Index of the layout (world) in the env's pool.
        pose: Start pose ``(x, y, theta)``, metres and radians.
        goal: Goal ``(x, y)``, metres.
        geodesic: Geodesic start-goal distance, metres (``info["geodesic_distance"]``).
        ranges: ``(61,)`` lidar ranges at the start pose in metres; None without a lidar.
    """

    layout: int
    pose: tuple[float, float, float]
    goal: tuple[float, float]
    geodesic: float
    ranges: np.ndarray | None = None


@lru_cache(maxsize=512)
def hospital_layout(seed: int) -> tuple[FloorPlan, NavMasks]:
    """The hospital plan of ``seed`` and its sampling masks, generated once per process."""
    plan = generate_hospital(seed)
    return plan, nav_masks(plan)


@lru_cache(maxsize=4)
def empty_room(size_m: float = 20.0) -> FloorPlan:
    """A square room ``size_m`` wide with 0.1 m walls and nothing inside (5 cm cells)."""
    n = int(round(size_m / 0.05))
    grid = np.zeros((n, n), dtype=np.int8)
    grid[:2, :] = grid[-2:, :] = grid[:, :2] = grid[:, -2:] = OCCUPIED
    return FloorPlan(grid, 0.05, (0.0, 0.0), name=f"empty-{size_m:g}m")


def check_action(action: Any) -> np.ndarray:
    """Validate a normalised action: two finite numbers.

    Values outside ``[-1, 1]`` are allowed (:func:`denormalise_action` clips them); NaN or
    infinite values, another shape, strings, ``None`` or other non-numbers are not.

    Args:
        action: Anything numpy reads as a ``(2,)`` array of numbers (an ndarray, a list, a tensor).

    Returns:
        The action as a ``(2,)`` float64 array (a copy; float32 values are converted exactly).

    Raises:
        ValueError: ``action`` is not two finite numbers.
    """
    try:
        arr = np.asarray(action)
    except Exception as err:  # e.g. a ragged sequence
        raise ValueError(
            f"action must be 2 finite numbers (a0, a1), got {action!r}: {err}"
        ) from None
    if arr.dtype.kind not in "iuf" or arr.shape != (2,):
        raise ValueError(
            f"action must be 2 finite numbers (a0, a1), got {action!r} "
            f"(dtype {arr.dtype}, shape {arr.shape})"
        )
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"action must be 2 finite numbers (a0, a1), got {action!r}")
    return arr


def denormalise_action(action: Any) -> tuple[float, float]:
    """Map a normalised action in ``[-1, 1]^2`` to ``(v, w)``: v in [0, 1] m/s, w in [-1, 1] rad/s.

    ``v = (a0 + 1) / 2 * v_max`` and ``w = a1 * w_max`` (Pioneer 3-AT limits); out-of-range values
    are clipped first.

    Raises:
        ValueError: ``action`` is not two finite numbers (:func:`check_action`).
    """
    a = check_action(action)
    a0 = min(max(float(a[0]), -1.0), 1.0)
    a1 = min(max(float(a[1]), -1.0), 1.0)
    return 0.5 * (a0 + 1.0) * PIONEER_3AT.v_max, a1 * PIONEER_3AT.w_max


def normalise_command(v: float, w: float) -> np.ndarray:
    """Inverse of :func:`denormalise_action`: ``(v, w)`` in SI units to a float32 action."""
    a = np.array([2.0 * v / PIONEER_3AT.v_max - 1.0, w / PIONEER_3AT.w_max], dtype=np.float32)
    return np.clip(a, -1.0, 1.0)


def goal_range_bearing(
    pose: tuple[float, float, float], goal: tuple[float, float]
) -> tuple[float, float]:
    """Goal distance ``r`` (metres, at most ``R_MAX``) and bearing (radians, robot frame, CCW).

    The bearing is wrapped to ``[-pi, pi)``.
    """
    x, y, th = pose
    dx, dy = goal[0] - x, goal[1] - y
    r = min(math.hypot(dx, dy), R_MAX)
    bearing = (math.atan2(dy, dx) - th + math.pi) % (2.0 * math.pi) - math.pi
    return r, bearing


class ShortRangeNavBase(gym.Env):
    """The step and reset shared by the navigation envs; a subclass fills in five hooks.

    Hooks (each subclass overrides the first three):

    * ``_make_world(k)``: the :class:`~cso_tutorial.world.World` of layout ``k`` (built once, kept
      until a seeded reset).
    * ``_sample_episode()``: an :class:`Episode` drawn from ``self.np_random``, the robot placed.
    * ``_observe(pose)``: the observation at ``pose`` (reads ``self._ranges`` if it has a lidar).
    * ``_read_sensors()``: the lidar ranges after a step, metres (default: None, no lidar); and
      ``_min_range()``: the shortest of them (default: infinity).
    * ``_out_of_range()``: True to end the episode as :attr:`Outcome.OUT_OF_RANGE` (default never).
    * ``_make_potential(goal)``: the episode's shaping potential ``Phi(x, y)`` (default: minus
      the straight distance to the goal, the geodesic one in an empty room).

    A step drives the robot for ``DT`` seconds, reads the sensors, judges the :class:`Outcome`
    (collision first, then goal, then out of range, then the step limit) and pays the reward:
    the mode's reward plus, with ``shaping_weight > 0``, the potential-based term
    ``w_t * (gamma * Phi(s') - Phi(s))`` (:class:`~cso_tutorial.navigation.shaping.
    PotentialShaping`; ``Phi(s') = 0`` on a terminating step). ``total_steps`` counts the env's
    steps over its life (the annealing clock; set it to resume an annealed run).

    Args:
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        reward_mode: ``"sparse"`` or ``"shaped"``.
        max_episode_steps: Step limit before truncation (>= 1).
        shaping_weight: Weight of the potential-based term at the first step (0, the default:
            off, and nothing is computed for it).
        shaping_gamma: Its discount, in ``(0, 1]`` (the agent's own).
        shaping_anneal_steps: None, or the env steps over which the weight falls linearly to 0
            (0 from that step on).

    Raises:
        ValueError: An argument outside the values above, or ``shaping_weight > 0`` with
            ``reward_mode="shaped"`` (two shapings of one reward: choose one).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        reward_mode: str = "sparse",
        max_episode_steps: int = 300,
        *,
        shaping_weight: float = 0.0,
        shaping_gamma: float = 0.99,
        shaping_anneal_steps: int | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode must be one of {REWARD_MODES}, got {reward_mode!r}")
        if int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        self.shaping = PotentialShaping(
            float(shaping_weight), float(shaping_gamma), shaping_anneal_steps
        )
        if self.shaping.enabled and reward_mode == "shaped":
            raise ValueError(
                "shaping_weight > 0 shapes the sparse reward; reward_mode='shaped' already adds "
                "progress shaping: use one of them"
            )
        self.render_mode = render_mode
        self.reward_mode = reward_mode
        self.max_episode_steps = int(max_episode_steps)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._worlds: dict[int, World] = {}
        self.world: World | None = None
        self.plan: FloorPlan | None = None
        self.layout_index = -1
        self.goal = (0.0, 0.0)
        self._ranges: np.ndarray | None = None
        self._geodesic = float("nan")
        self._steps = 0
        self._path = 0.0
        self._dist = self._start_dist = float("nan")
        self._fig = None
        self._trail: list[tuple[float, float]] = []
        self.total_steps = 0  # env steps over the env's life: the annealing clock
        self._potential = None  # the episode's Phi(x, y), when shaping is paid
        self._phi = float("nan")  # Phi at the current pose
        self._seeded = False  # the current reset was given a seed
        self._reset_options: dict[str, Any] = {}
        self._prefetched = None  # (StepResult, ranges) of the next step, computed in a batch

    # ------------------------------------------------------------------------------- hooks
    def _make_world(self, k: int) -> World:
        raise NotImplementedError

    def _check_options(self, options: dict[str, Any]) -> None:
        """Raise ValueError for a bad ``reset`` option, before the reset changes anything
        (default: every option is ignored)."""

    def _sample_episode(self) -> Episode:
        raise NotImplementedError

    def _observe(self, pose: tuple[float, float, float]) -> np.ndarray:
        raise NotImplementedError

    def _read_sensors(self) -> np.ndarray | None:
        return None

    def _min_range(self) -> float:
        return float("inf")

    def _out_of_range(self) -> bool:
        return False

    def _draw_sensor(self, ax) -> None:
        """Draw what the sensor sees on ``ax`` (default: nothing)."""

    def _draw_guide(self, ax) -> None:
        """Draw the guide's map and waypoint on ``ax`` (default: nothing)."""

    def _make_potential(self, goal: tuple[float, float]):
        """The episode's shaping potential ``Phi(x, y)`` in metres (default: straight distance)."""
        return EuclideanPotential(goal)

    def set_total_steps(self, n: int) -> None:
        """Set the env's step count, the clock of the shaping's annealing (a resumed run sets
        each env's share of the steps already trained; a method so ``VecEnv.env_method`` reaches
        it through wrappers and worker processes).

        Raises:
            ValueError: ``n`` not an int >= 0.
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise ValueError(f"total_steps must be an int >= 0, got {n!r}")
        self.total_steps = int(n)

    @property
    def shaping_weight(self) -> float:
        """Weight of the shaping term on the next step (0 when shaping is off or annealed)."""
        return self.shaping.weight_at(self.total_steps)

    # ---------------------------------------------------------------------------- episodes
    def _world(self, k: int) -> World:
        """The world of layout ``k``, built by ``_make_world`` on first use."""
        world = self._worlds.get(k)
        if world is None:
            world = self._worlds[k] = self._make_world(k)
        return world

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._check_options(options or {})
        super().reset(seed=seed)
        self._prefetched = None
        if seed is not None:
            self._worlds.clear()  # fresh pymunk spaces: bit-exact seeded episodes
        self._seeded = seed is not None
        self._reset_options = dict(options or {})
        episode = self._sample_episode()
        self._begin(episode)
        obs = self._observe(episode.pose)
        info = self.episode_info(Outcome.RUNNING, beam_collision=False, contact=False)
        if self.shaping.enabled:
            info.update(self._start_shaping(episode.pose))
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _begin(self, episode: Episode) -> None:
        """Make ``episode`` the current one: world, goal, counters, trail."""
        pose, goal = episode.pose, episode.goal
        self.layout_index = episode.layout
        self.world = self._world(episode.layout)
        self.plan = self.world.plan
        self.goal = goal
        self._geodesic = episode.geodesic
        self._ranges = episode.ranges
        self._steps = 0
        self._path = 0.0
        self._dist = self._start_dist = math.hypot(goal[0] - pose[0], goal[1] - pose[1])
        self._trail = [(pose[0], pose[1])]

    def _start_shaping(self, pose: tuple[float, float, float]) -> dict[str, float]:
        """Build the episode's potential (skipped once the weight has annealed to 0).

        Returns:
            The shaping keys of the reset's ``info``: ``potential`` (``Phi(s_0)``, metres; NaN
            when skipped), ``shaping`` (0) and ``shaping_weight``.
        """
        weight = self.shaping_weight
        self._potential = self._make_potential(self.goal) if weight > 0 else None
        self._phi = float("nan") if self._potential is None else self._potential(*pose[:2])
        return {"potential": self._phi, "shaping": 0.0, "shaping_weight": weight}

    def _shape(self, outcome: Outcome, pose: tuple[float, float, float]) -> dict[str, float]:
        """The shaping of the step just taken, ``F = gamma * Phi(s') - Phi(s)`` (0 without a
        potential), with ``Phi(s') = 0`` if ``outcome`` terminates the episode.

        Returns:
            The step's shaping ``info`` keys: ``potential`` (``Phi`` at the new pose, metres,
            never zeroed), ``shaping`` (``F``, unweighted) and ``shaping_weight`` (``w_t``); the
            reward gets ``shaping_weight * shaping``.
        """
        weight = self.shaping_weight
        if self._potential is None:
            return {"potential": float("nan"), "shaping": 0.0, "shaping_weight": weight}
        phi = self._potential(pose[0], pose[1])
        term = self.shaping.term(self._phi, phi, outcome.terminated)
        self._phi = phi
        return {"potential": phi, "shaping": term, "shaping_weight": weight}

    def prefetch(self, result, ranges: np.ndarray | None) -> None:
        """Hand the next :meth:`step` its world step and sensor reading, computed outside.

        :class:`~cso_tutorial.navigation.vec.BatchedNavVecEnv` drives all its envs' worlds in one
        numpy pass (:mod:`cso_tutorial.world.batch`) and then steps each env, which uses these
        instead of stepping its own world and reading its own sensors. Used once.

        Args:
            result: The :class:`~cso_tutorial.world.sim.StepResult` of driving this env's world
                with the next step's action (the world already moved).
            ranges: The lidar ranges at the new pose, metres (None: read them in ``step``).
        """
        self._prefetched = (result, ranges)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        if self._prefetched is None:
            v, w = denormalise_action(action)  # raises ValueError before anything changes
            result, ranges = self.world.step(v, w), None
        else:  # the batched vec env checked the action before it drove the world
            (result, ranges), self._prefetched = self._prefetched, None
        self._steps += 1
        self._path += result.distance
        pose = result.pose
        self._trail.append((pose[0], pose[1]))
        self._ranges = self._read_sensors() if ranges is None else ranges
        obs = self._observe(pose)
        prev = self._dist
        self._dist = math.hypot(self.goal[0] - pose[0], self.goal[1] - pose[1])
        beam = self._min_range() < COLLISION_RANGE
        contact = bool(result.collided)
        outcome = self.judge(beam_collision=beam, contact=contact)
        reward = self.step_reward(outcome, progress=prev - self._dist)
        info = self.episode_info(outcome, beam_collision=beam, contact=contact)
        if self.shaping.enabled:
            info.update(self._shape(outcome, pose))
            reward += info["shaping_weight"] * info["shaping"]
        self.total_steps += 1
        if self.render_mode == "human":
            self.render()
        return obs, reward, outcome.terminated, outcome.truncated, info

    def judge(self, *, beam_collision: bool, contact: bool) -> Outcome:
        """The outcome of the step just taken: collision, goal, out of range, step limit."""
        if beam_collision or contact:
            return Outcome.COLLISION
        if self._dist < GOAL_RADIUS:
            return Outcome.SUCCESS
        if self._out_of_range():
            return Outcome.OUT_OF_RANGE
        if self._steps >= self.max_episode_steps:
            return Outcome.TIMEOUT
        return Outcome.RUNNING

    def step_reward(self, outcome: Outcome, *, progress: float) -> float:
        """+1 at the goal, -1 on a collision, plus ``PROGRESS_WEIGHT * progress`` if shaped.

        Args:
            outcome: The step's outcome.
            progress: Goal distance gained this step, metres (negative when moving away).
        """
        if outcome is Outcome.SUCCESS:
            reward = 1.0
        elif outcome is Outcome.COLLISION:
            reward = -1.0
        else:
            reward = 0.0
        if self.reward_mode == "shaped":
            reward += PROGRESS_WEIGHT * progress
        return float(reward)

    def episode_info(
        self, outcome: Outcome, *, beam_collision: bool, contact: bool
    ) -> dict[str, Any]:
        """The ``info`` dict of a reset or step (keys in the subclasses' Episode End)."""
        success = outcome is Outcome.SUCCESS
        return {
            "outcome": outcome,
            "is_success": success,
            "success": success,
            "collision": outcome is Outcome.COLLISION,
            "beam_collision": beam_collision,
            "contact": contact,
            "out_of_range": outcome is Outcome.OUT_OF_RANGE,
            "distance_to_goal": self._dist,
            "start_distance": self._start_dist,
            "path_length": self._path,
            "geodesic_distance": self._geodesic,
            "min_range": self._min_range(),
            "layout": self.layout_index,
        }

    def _goal_observation(
        self,
        pose: tuple[float, float, float],
        size: int,
        target: tuple[float, float] | None = None,
    ) -> np.ndarray:
        """A float32 observation of ``size`` entries with the polar coordinates of ``target``
        (default: the goal) in 0 and 1.

        Every entry is inside the space by construction (r <= R_MAX, bearing in [-pi, pi)): no
        clip needed.
        """
        r, bearing = goal_range_bearing(pose, self.goal if target is None else target)
        obs = np.empty(size, dtype=np.float32)
        obs[0] = r / R_SCALE
        obs[1] = max(bearing / math.pi, -1.0)
        return obs

    # ------------------------------------------------------------------------------ render
    def render(self) -> np.ndarray | None:
        """Draw the plan, goal, trail, robot and scan; an RGB array in ``"rgb_array"`` mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to the env")
            return None
        if self.world is None:
            raise RuntimeError("call reset() before render()")
        from matplotlib.patches import Circle

        from ..viz.plots import draw_floorplan, draw_robot

        fig = self._figure()
        fig.clear()
        ax = fig.add_subplot(1, 1, 1)
        draw_floorplan(
            self.plan, ax=ax, title=f"{self.plan.name}  step {self._steps}  d = {self._dist:.2f} m"
        )
        ax.add_patch(Circle(self.goal, GOAL_RADIUS, fc="tab:green", alpha=0.5, zorder=3))
        trail = np.asarray(self._trail)
        ax.plot(trail[:, 0], trail[:, 1], color="tab:blue", lw=1.0, zorder=4)
        self._draw_sensor(ax)
        self._draw_guide(ax)
        draw_robot(ax, self.world.pose, self.world.robot)
        fig.canvas.draw()
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            plt.pause(1.0 / self.metadata["render_fps"])
            return None
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()

    def _figure(self):
        """The figure drawn on: a pyplot window (``"human"``) or an off-screen canvas."""
        if self._fig is None:
            if self.render_mode == "human":
                import matplotlib.pyplot as plt

                plt.ion()
                self._fig = plt.figure(figsize=(7, 5))
            else:
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                from matplotlib.figure import Figure

                self._fig = Figure(figsize=(7, 5), dpi=80)
                FigureCanvasAgg(self._fig)
        return self._fig

    def close(self) -> None:
        if self._fig is not None and self.render_mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None


def check_goal_distance(goal_distance) -> tuple[float, float]:
    """``goal_distance`` as a ``(min, max)`` pair of floats, metres, or a ValueError.

    Both must be finite real numbers (not bools, not strings) with
    ``0 < min <= max <= MAX_GOAL_DISTANCE``: no layout holds a start and a goal farther apart.
    """
    try:
        lo, hi = goal_distance
    except (TypeError, ValueError):
        raise ValueError(
            f"goal_distance must be a pair (min, max) of metres, got {goal_distance!r}"
        ) from None
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise ValueError(
                f"goal_distance must be two numbers (min, max) in metres, got {goal_distance!r}"
            )
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi <= MAX_GOAL_DISTANCE):
        raise ValueError(
            f"goal_distance must be (min, max) with 0 < min <= max <= {MAX_GOAL_DISTANCE:.2f} "
            f"metres (the diagonal of the largest hospital layout), got {goal_distance!r}"
        )
    return lo, hi


class ShortRangeNavEnv(ShortRangeNavBase):
    """Drive a Pioneer 3-AT to a goal 1-10 m away in a hospital, avoiding walls, beds and people.

    ## Description

    The standard task of the short-range paper (section III.A) in a 2D pymunk world instead of
    Gazebo. Each episode picks a layout from a fixed pool of generated hospital plans (corridors,
    wards with beds and bedside tables, chairs, carts, standing people as circles), a
    collision-free start pose and a goal 1 to 10 m away (straight line) that the robot body can
    reach. The robot carries the paper's lidar: 180 degrees, 61 beams, 0.08 to 10 m, mounted
    0.16 m ahead of the centre.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``, normalised as SB3 expects; ``step`` de-normalises it (the
    paper's step method, item 1, and :func:`denormalise_action`):

    | index | meaning       | de-normalised                     |
    |-------|---------------|-----------------------------------|
    | 0     | linear speed  | ``v = (a0 + 1) / 2`` in [0, 1] m/s (no reversing) |
    | 1     | angular speed | ``w = a1`` in [-1, 1] rad/s         |

    Each command is held for ``dt = 0.1 s``: at most 0.1 m per step. Finite values outside
    ``[-1, 1]`` are clipped; an action that is not two finite numbers (NaN, inf, another shape, a
    string, ``None``) raises ``ValueError`` before the env changes.

    ## Observation Space

    ``Box(float32, (63,))``, normalised; the paper's quantities are recovered by the scales below.

    | index | quantity                                | raw units, bounds | observation, bounds  |
    |-------|-----------------------------------------|-------------------|----------------------|
    | 0     | goal distance r from the robot centre   | m, [0, 60]        | r / 10, [0, 6]       |
    | 1     | goal bearing theta, robot frame, CCW    | rad, [-pi, pi)    | theta / pi, [-1, 1]  |
    | 2..62 | lidar range k, beam at -90 + 3k degrees | m, [0.08, 10]     | range / 10, [0.008, 1] |

    With ``guide="map"`` (or ``"map_route"``) entries 0 and 1 are the distance and bearing of the
    guide's waypoint
    instead of the goal's (:class:`~cso_tutorial.navigation.guide.MapGuide`: a point 0.8 m down
    the path that Fast Marching plans on the cells the robot's own lidar has hit so far, unseen
    space counted free; the goal itself within 0.8 m). The space is the same.

    ## Rewards

    ``reward_mode="sparse"`` (default, the paper's equation 1): +1 when the goal is reached, -1 on
    a collision, 0 otherwise. ``reward_mode="shaped"`` adds progress toward the goal on every step:
    ``0.1 * (d_{t-1} - d_t)`` with d in metres (0.1 per metre gained, negative when moving away),
    plus the same terminal +1 / -1. The shaped return of an episode is therefore
    ``0.1 * (d_0 - d_T)`` plus the terminal term.

    Potential-based shaping (``shaping_weight = w > 0``, with ``reward_mode="sparse"``; Ng,
    Harada and Russell 1999): each step adds ``w_t * (gamma * Phi(s') - Phi(s))`` with
    ``Phi = -D``, ``D`` the geodesic distance (metres, around the obstacles, Fast Marching from
    the goal once per episode, :class:`~cso_tutorial.navigation.shaping.GeodesicPotential`), and
    ``Phi(s') = 0`` on the step that terminates the episode, so the optimal policies are the
    sparse task's. ``w_t`` is ``w``, or falls linearly to 0 over ``shaping_anneal_steps`` env
    steps. ``info`` then also holds ``potential`` (``Phi`` at the pose), ``shaping`` (the
    unweighted term) and ``shaping_weight`` (``w_t``).

    ## Starting State

    A layout drawn uniformly from the pool; the start is a cell centre with clearance >= 0.45 m
    (the robot can turn in place; every beam reads >= 0.30 m), heading uniform in [-pi, pi). The
    goal is a cell with clearance >= 0.40 m in the start's connected component of cells with
    clearance >= 0.35 m (the robot's half width plus 0.1 m), so the robot can reach it, at a
    straight-line distance d ~ U(1, 10) m in a uniform direction, and with a geodesic distance of
    at most ``max_detour * d`` (d itself when the straight segment keeps 0.35 m clearance, else
    Fast Marching on 0.2 m blocks, :func:`~cso_tutorial.navigation.hospital.geodesic_from`).
    That is the paper's short-range task, a local planner fed by a global one: goals behind a
    wall whose door is far away are excluded (they need a map, not a reactive policy). All draws
    come from ``self.np_random``.

    Layouts: the fixed pool (default: ``n_layouts`` layouts, hospital seeds ``layout_seed + k``,
    built once per process), or with ``layout_split`` the split's procedural layouts (hospital
    seeds of :data:`~cso_tutorial.navigation.layouts.LAYOUT_SPLITS`, disjoint between train,
    validation and test and from the fixed pools; generated on first use, the last
    ``LAYOUT_CACHE`` kept). A seeded reset always draws its layout; an unseeded one keeps the
    current layout for ``episodes_per_layout`` episodes in all (1: a new draw every episode).
    A split layout without a start/goal pair is skipped for another draw.
    ``reset(options={"layout": k})`` forces layout ``k`` (0-based in the pool or split; an
    integer: a float or a bool is refused before the reset changes anything).
    ``hospital_seed`` is the current layout's hospital seed.

    ## Episode End

    Terminated: the goal is reached (robot centre within 0.40 m, ``info["success"]``), or a
    collision (``info["collision"]``): any beam shorter than 0.25 m (``info["beam_collision"]``,
    the paper's rule) or physical contact of the footprint with an obstacle reported by the
    simulator (``info["contact"]``, e.g. the unseen rear corner while turning); a collision takes
    precedence over reaching the goal in the same step. Truncated: ``max_episode_steps``
    (default 300, the episode length the paper's A2C plateaus at, Fig. 9) steps without
    termination. ``info["outcome"]`` is the step's :class:`Outcome`; ``info`` also holds
    ``distance_to_goal``, ``start_distance``, ``path_length``, ``geodesic_distance`` (metres),
    ``min_range`` (shortest beam, metres) and ``layout`` (index in the pool or split), plus the
    shaping keys of Rewards when shaping is on.

    ## Arguments

    * ``render_mode``: ``None``, ``"rgb_array"`` (an ``(H, W, 3)`` uint8 frame) or ``"human"``
      (a matplotlib window, redrawn each step).
    * ``reward_mode``: ``"sparse"`` or ``"shaped"`` (see Rewards).
    * ``max_episode_steps``: step limit before truncation.
    * ``n_layouts``: size of the layout pool (default 16); layout k is
      ``generate_hospital(layout_seed + k)``. With ``layout_split``: the first ``n_layouts``
      layouts of the split (default: all of it, a million for ``"train"``).
    * ``layout_seed``: first hospital seed of the pool (use another one for held-out layouts);
      must stay 0 with ``layout_split``.
    * ``goal_distance``: ``(min, max)`` straight-line goal distance in metres, finite, with
      ``0 < min <= max <= MAX_GOAL_DISTANCE`` (:func:`check_goal_distance`).
    * ``max_detour``: largest geodesic over straight-line goal distance (>= 1).
    * ``layout_split``: None (the fixed pool) or ``"train"``, ``"validation"``, ``"test"``.
    * ``episodes_per_layout``: unseeded episodes per drawn layout (>= 1; above 1 amortises the
      20-30 ms a new split layout costs).
    * ``shaping_weight``, ``shaping_gamma``, ``shaping_anneal_steps``: potential-based shaping
      (see Rewards; weight 0, the default, is off).
    * ``guide``: ``"none"`` (the paper's observation), ``"map"`` or ``"map_route"`` (see
      Observation Space; :data:`~cso_tutorial.navigation.guide.GUIDE_SETTINGS`); ``self.guide``
      is the :class:`~cso_tutorial.navigation.guide.MapGuide` (None without).

    ## Version History

    * v0: initial version.

    Design note: the pool is fixed by ``layout_seed`` rather than drawn from ``np_random`` so that
    ``reset(seed=s)`` gives the same episode whatever came before (with a split too: the layout
    index is drawn from the seeded ``np_random``). ``reset`` with an explicit seed
    also rebuilds the pymunk space of the chosen layout, so no cached contact state of an earlier
    episode can change a single bit of a seeded episode.
    """

    #: Start poses tried per episode before giving up, and goals tried per start pose.
    START_TRIES, GOAL_TRIES = 200, 30
    #: Size of the fixed pool when ``n_layouts`` is not given.
    POOL_SIZE = 16
    #: Split layouts (plan, masks, world) an env keeps; the least recently used go first.
    LAYOUT_CACHE = 4
    #: Split layouts tried for one episode before giving up.
    LAYOUT_TRIES = 10

    def __init__(
        self,
        render_mode: str | None = None,
        reward_mode: str = "sparse",
        max_episode_steps: int = 300,
        n_layouts: int | None = None,
        layout_seed: int = 0,
        goal_distance: tuple[float, float] = (1.0, 10.0),
        max_detour: float = 1.5,
        *,
        layout_split: str | None = None,
        episodes_per_layout: int = 1,
        shaping_weight: float = 0.0,
        shaping_gamma: float = 0.99,
        shaping_anneal_steps: int | None = None,
        guide: str = "none",
    ) -> None:
        super().__init__(
            render_mode,
            reward_mode,
            max_episode_steps,
            shaping_weight=shaping_weight,
            shaping_gamma=shaping_gamma,
            shaping_anneal_steps=shaping_anneal_steps,
        )
        check_guide(guide)
        self.guide = None if guide == "none" else MapGuide(**GUIDE_SETTINGS[guide])
        self.waypoint: tuple[float, float] | None = None  # the guide's last waypoint
        self.layout_split = layout_split
        self.n_layouts = self._pool_size(n_layouts, layout_seed)
        if int(episodes_per_layout) < 1:
            raise ValueError(f"episodes_per_layout must be >= 1, got {episodes_per_layout}")
        self.episodes_per_layout = int(episodes_per_layout)
        self._layouts: OrderedDict[int, tuple[FloorPlan, NavMasks]] = OrderedDict()
        self._layout_uses = 0  # episodes begun in the current layout since it was drawn
        self.set_goal_distance(goal_distance)
        if not max_detour >= 1.0:
            raise ValueError(
                f"max_detour must be >= 1 (geodesic over straight distance), got {max_detour}"
            )
        self.layout_seed = int(layout_seed)
        self.max_detour = float(max_detour)
        n = PIONEER_LIDAR.n_beams
        low = np.concatenate([[0.0, -1.0], np.full(n, PIONEER_LIDAR.range_min / R_SCALE)])
        high = np.concatenate(
            [[R_MAX / R_SCALE, 1.0], np.full(n, PIONEER_LIDAR.range_max / R_SCALE)]
        )
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self._ranges = np.full(n, PIONEER_LIDAR.range_max)

    def _pool_size(self, n_layouts: int | None, layout_seed: int) -> int:
        """The number of layouts to draw from (``n_layouts`` resolved and checked)."""
        if self.layout_split is None:
            n = self.POOL_SIZE if n_layouts is None else int(n_layouts)
        else:
            size = split_size(check_split(self.layout_split))
            if int(layout_seed) != 0:
                raise ValueError(
                    f"layout_seed ({layout_seed}) picks the fixed pool's seeds; with "
                    f"layout_split={self.layout_split!r} the split's seeds are used: leave it 0"
                )
            n = size if n_layouts is None else int(n_layouts)
            if n > size:
                raise ValueError(f"n_layouts must be <= {size} for {self.layout_split!r}, got {n}")
        if n < 1:
            raise ValueError(f"n_layouts must be >= 1, got {n_layouts}")
        return n

    def set_goal_distance(self, goal_distance: tuple[float, float]) -> None:
        """Set the ``(min, max)`` straight-line goal distance of the next episodes, metres.

        A method rather than the attribute so that ``VecEnv.env_method`` reaches this env through
        its wrappers (``VecEnv.set_attr`` sets the outermost gymnasium wrapper's attribute only):
        the goal-distance curricula of the study call it.

        Raises:
            ValueError: Not two finite numbers ``0 < min <= max <= MAX_GOAL_DISTANCE``
                (:func:`check_goal_distance`).
        """
        self.goal_distance = check_goal_distance(goal_distance)

    # ----------------------------------------------------------------------------- layouts
    def hospital_seed_of(self, k: int) -> int:
        """The hospital seed of layout ``k`` (``layout_seed + k``, or the split's ``k``-th)."""
        if self.layout_split is None:
            return self.layout_seed + int(k)
        return split_layout_seed(self.layout_split, k)

    @property
    def hospital_seed(self) -> int:
        """The hospital seed of the current episode's layout (-1 before the first reset)."""
        return -1 if self.layout_index < 0 else self.hospital_seed_of(self.layout_index)

    def _layout(self, k: int) -> tuple[FloorPlan, NavMasks]:
        """Plan and masks of layout ``k``: from the process-wide cache for the fixed pool; for a
        split, generated on first use and kept among the last ``LAYOUT_CACHE`` (an evicted
        layout's world goes too)."""
        if self.layout_split is None:
            return hospital_layout(self.layout_seed + k)
        layout = self._layouts.get(k)
        if layout is not None:
            self._layouts.move_to_end(k)
            return layout
        plan = generate_hospital(self.hospital_seed_of(k))
        layout = self._layouts[k] = (plan, nav_masks(plan))
        while len(self._layouts) > self.LAYOUT_CACHE:
            old, _ = self._layouts.popitem(last=False)
            self._worlds.pop(old, None)
        return layout

    def _check_options(self, options: dict[str, Any]) -> None:
        """``options["layout"]``, when given and not None, must be an integer (not a bool, not a
        float, however integral) in ``[0, n_layouts)``; ValueError otherwise."""
        forced = options.get("layout")
        if forced is None:
            return
        if isinstance(forced, bool) or not isinstance(forced, int | np.integer):
            raise ValueError(
                f"options['layout'] must be an integer layout index in [0, {self.n_layouts}), "
                f"got {forced!r} ({type(forced).__name__})"
            )
        if not 0 <= forced < self.n_layouts:
            raise ValueError(f"options['layout'] must be in [0, {self.n_layouts}), got {forced!r}")

    def _choose_layout(self) -> int:
        """The layout of the next episode: ``options["layout"]`` when given (checked by
        :meth:`_check_options`); the current one while it has begun fewer than
        ``episodes_per_layout`` unseeded episodes; else a draw from ``self.np_random`` (always,
        in the default setting)."""
        forced = self._reset_options.get("layout")
        if forced is not None:
            k = int(forced)
            self._layout_uses = 0
        elif self._seeded or self.layout_index < 0 or self._layout_uses >= self.episodes_per_layout:
            k = int(self.np_random.integers(self.n_layouts))
            self._layout_uses = 0
        else:
            k = self.layout_index
        self._layout_uses += 1
        return k

    # ------------------------------------------------------------------------------- hooks
    def _make_world(self, k: int) -> World:
        plan, _ = self._layout(k)
        return World(plan, PIONEER_3AT, PIONEER_LIDAR, dt=DT)

    def _make_potential(self, goal: tuple[float, float]) -> GeodesicPotential:
        """Minus the geodesic distance to ``goal`` in the current layout (once per episode)."""
        plan, masks = self._layout(self.layout_index)
        return GeodesicPotential(plan, masks, goal)

    def geodesic_potential(self) -> GeodesicPotential:
        """The current episode's geodesic field to the goal (a fresh one per call, about a
        millisecond): what the shaping pays on, and what a privileged teacher plans with
        (:class:`~cso_tutorial.navigation.baseline.GeodesicExpert`); no policy observes it.

        Raises:
            RuntimeError: Before the first ``reset``.
        """
        if self.layout_index < 0:
            raise RuntimeError("call reset() before geodesic_potential()")
        return self._make_potential(self.goal)

    def _begin(self, episode: Episode) -> None:
        super()._begin(episode)
        if self.guide is not None:
            self.guide.reset(episode.pose, episode.goal)

    def _observe(self, pose: tuple[float, float, float]) -> np.ndarray:
        """Goal (or, with the guide, waypoint) polar coordinates and the lidar ranges
        (``self._ranges``) scaled by ``R_SCALE``."""
        if self.guide is not None:
            self.waypoint = self.guide.update(pose, self._ranges)
        obs = self._goal_observation(pose, 2 + len(self._ranges), self.waypoint)
        obs[2:] = self._ranges / R_SCALE
        return obs

    def _read_sensors(self) -> np.ndarray:
        return self.world.scan().ranges

    def _min_range(self) -> float:
        return float(self._ranges.min())

    def _draw_sensor(self, ax) -> None:
        from ..viz.plots import draw_scan

        draw_scan(ax, self.world.scan())

    def _draw_guide(self, ax) -> None:
        """The cells the guide has marked (orange) and its waypoint (a purple cross)."""
        guide = self.guide
        if guide is None or self.waypoint is None:
            return
        i, j = np.nonzero(guide.hits)
        if len(i):
            ax.scatter(*guide.centre(i, j), s=4, c="tab:orange", marker="s", zorder=3)
        ax.plot(*self.waypoint, marker="x", color="tab:purple", ms=9, mew=2, zorder=6)

    def _sample_episode(self) -> Episode:
        """Layout, start pose and goal (see Starting State), drawn from ``self.np_random``.

        1. Choose the layout (:meth:`_choose_layout`).
        2. Draw a start and a goal in it (:meth:`_episode_in`). In a split, a layout without a
           start/goal pair is replaced by a new draw, up to ``LAYOUT_TRIES`` layouts (unless
           ``options["layout"]`` forced it).

        Raises:
            RuntimeError: No start/goal pair after ``START_TRIES`` start poses (in every layout
                tried).
        """
        forced = self._reset_options.get("layout") is not None
        tries = 1 if self.layout_split is None or forced else self.LAYOUT_TRIES
        for _ in range(tries):
            k = self._choose_layout()
            episode = self._episode_in(k)
            if episode is not None:
                return episode
            self._layout_uses = self.episodes_per_layout  # draw another layout next
        plan, _ = self._layout(k)
        raise RuntimeError(
            f"no start/goal pair found in {plan.name} after {self.START_TRIES} tries"
            + ("" if tries == 1 else f" (nor in {tries - 1} other layouts)")
        )

    def _episode_in(self, k: int) -> Episode | None:
        """An episode in layout ``k``, or None.

        Up to ``START_TRIES`` times: draw a start cell and heading, draw a goal for it
        (:meth:`_draw_goal`), and place the robot there (:meth:`_place_robot`); the first start
        that gets both is the episode.
        """
        rng = self.np_random
        plan, masks = self._layout(k)
        world = self._world(k)
        for _ in range(self.START_TRIES):
            i, j = masks.start_cells[int(rng.integers(len(masks.start_cells)))]
            x, y = (float(v) for v in plan.cell_to_world(i, j))
            th = float(rng.uniform(-math.pi, math.pi))
            drawn = self._draw_goal(plan, masks, x, y, label=masks.component[i, j])
            if drawn is None:
                continue
            goal, geodesic = drawn
            pose = (x, y, th)
            ranges = self._place_robot(world, pose)
            if ranges is None:
                continue
            return Episode(k, pose, goal, geodesic, ranges)
        return None

    def _draw_goal(
        self, plan: FloorPlan, masks: NavMasks, x: float, y: float, *, label: int
    ) -> tuple[tuple[float, float], float] | None:
        """A reachable goal for the start ``(x, y)`` and its geodesic distance, or None.

        Candidates are drawn by distance and bearing (``GOAL_TRIES`` of them). A candidate must be
        a goal cell of the start's component (``label``); on a free straight segment (every point
        with path clearance) its geodesic is the straight distance, otherwise the Fast Marching
        distance from the start (computed once per start, only when needed) must stay within
        ``max_detour`` times the straight distance.
        """
        rng = self.np_random
        lo, hi = self.goal_distance
        f = masks.coarse
        geo = None
        for _ in range(self.GOAL_TRIES):
            d = float(rng.uniform(lo, hi))
            a = float(rng.uniform(-math.pi, math.pi))
            gx, gy = x + d * math.cos(a), y + d * math.sin(a)
            gi, gj = (int(v) for v in plan.world_to_cell(gx, gy))
            if not (
                plan.in_bounds_cell(gi, gj)
                and masks.goal_ok[gi, gj]
                and masks.component[gi, gj] == label
            ):
                continue
            if self._segment_clear(plan, masks, x, y, gx, gy, d):
                return (gx, gy), d
            if geo is None:
                geo = geodesic_from(plan, masks, x, y)
            bi, bj = min(gi // f, geo.shape[0] - 1), min(gj // f, geo.shape[1] - 1)
            if geo[bi, bj] <= self.max_detour * d:
                return (gx, gy), float(geo[bi, bj])
        return None

    @staticmethod
    def _place_robot(world: World, pose: tuple[float, float, float]) -> np.ndarray | None:
        """Put the robot at ``pose``; its lidar ranges (metres), or None if the pose is unfit.

        Unfit: the footprint overlaps an obstacle, or a beam reads less than 5 cm above the
        collision range (the episode would end at once).
        """
        try:
            world.reset(pose)
        except ValueError:
            return None
        ranges = world.scan().ranges
        if ranges.min() < COLLISION_RANGE + 0.05:
            return None
        return ranges

    @staticmethod
    def _segment_clear(
        plan: FloorPlan, masks: NavMasks, x0: float, y0: float, x1: float, y1: float, length: float
    ) -> bool:
        """True if every point (every 5 cm) of the segment has clearance >= PASS_CLEARANCE."""
        t = np.linspace(0.0, 1.0, max(2, int(length / plan.resolution) + 1))
        i, j = plan.world_to_cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
        return bool((masks.clearance[i, j] >= PASS_CLEARANCE).all())


class ShortRangeNavSimpleEnv(ShortRangeNavBase):
    """The paper's simplified task: reach a goal about 3 m away (our reading of the paper's "3
    meters away from the obstacle") in an empty room, goal-only input.

    ## Description

    The short-range paper, section III.C.2: before adding the lidar the authors checked the reward
    on a task without obstacles. A 20 x 20 m empty room; the robot starts 2.5-3.5 m from the goal
    and sees only the goal.

    ## Action Space

    As :class:`ShortRangeNavEnv`: ``Box(-1, 1, (2,), float32)`` de-normalised to v in [0, 1] m/s,
    w in [-1, 1] rad/s, held for 0.1 s; an action that is not two finite numbers raises
    ``ValueError`` before the env changes.

    ## Observation Space

    ``Box(float32, (2,))``: index 0 the goal distance r / 10 (r in metres, bounds [0, 6]), index 1
    the goal bearing theta / pi (theta in radians in the robot frame, bounds [-1, 1]).

    ## Rewards

    ``"sparse"`` (default, the paper's simplified reward): +1 when the goal is reached, 0
    otherwise (no collision is possible: the walls are farther than the range limit).
    ``"shaped"``: plus ``0.1 * (d_{t-1} - d_t)`` per step, d in metres. Potential-based shaping
    (``shaping_weight > 0``) as :class:`ShortRangeNavEnv`, ``Phi`` minus the straight distance
    to the goal (the geodesic one in an empty room).

    ## Starting State

    Goal uniform in the central 4 x 4 m square; start at distance ``U(2.5, 3.5)`` m from it in a
    uniform direction; heading uniform in [-pi, pi). All from ``self.np_random``.

    ## Episode End

    Terminated: the goal is reached (within 0.40 m), or the robot is more than 3.5 m farther from
    the goal than at the start (``info["out_of_range"]``). Truncated: ``max_episode_steps``
    (default 1000, the paper's value) steps. ``info`` has the keys of :class:`ShortRangeNavEnv`
    (``min_range`` is infinite: no lidar).

    ## Arguments

    ``render_mode``, ``reward_mode``, ``max_episode_steps``, ``shaping_weight``,
    ``shaping_gamma`` and ``shaping_anneal_steps`` as :class:`ShortRangeNavEnv`.

    ## Version History

    * v0: initial version.
    """

    #: Episode ends when the robot is this much farther from the goal than at the start, metres.
    RANGE_MARGIN = 3.5

    def __init__(
        self,
        render_mode: str | None = None,
        reward_mode: str = "sparse",
        max_episode_steps: int = 1000,
        *,
        shaping_weight: float = 0.0,
        shaping_gamma: float = 0.99,
        shaping_anneal_steps: int | None = None,
    ) -> None:
        super().__init__(
            render_mode,
            reward_mode,
            max_episode_steps,
            shaping_weight=shaping_weight,
            shaping_gamma=shaping_gamma,
            shaping_anneal_steps=shaping_anneal_steps,
        )
        self.observation_space = spaces.Box(
            np.array([0.0, -1.0], np.float32),
            np.array([R_MAX / R_SCALE, 1.0], np.float32),
            dtype=np.float32,
        )

    def _make_world(self, k: int) -> World:
        return World(empty_room(), PIONEER_3AT, None, dt=DT)

    def _observe(self, pose: tuple[float, float, float]) -> np.ndarray:
        return self._goal_observation(pose, 2)

    def _sample_episode(self) -> Episode:
        rng = self.np_random
        c = 0.5 * empty_room().width_m
        gx, gy = (float(v) for v in c + rng.uniform(-2.0, 2.0, size=2))
        d = rng.uniform(2.5, 3.5)
        a = rng.uniform(-math.pi, math.pi)
        th = float(rng.uniform(-math.pi, math.pi))
        pose = (gx + d * math.cos(a), gy + d * math.sin(a), th)
        self._world(0).reset(pose)
        return Episode(0, pose, (gx, gy), d)

    def _out_of_range(self) -> bool:
        return self._dist > self._start_dist + self.RANGE_MARGIN


def reset_cost_ms(resets: int = 100, seed: int = 0, warmup: int = 64, **env_kwargs: Any) -> float:
    """Mean wall time of an unseeded ``reset`` of a :class:`ShortRangeNavEnv`, milliseconds.

    The env is made with ``env_kwargs`` (e.g. ``layout_split="train"``, or nothing for the fixed
    pool), reset once with ``seed`` and ``warmup`` more times (for the fixed pool: enough to build
    the world of every layout of the default pool, as training would), then timed over
    ``resets`` unseeded resets, as a training env resets.
    """
    env = ShortRangeNavEnv(**env_kwargs)
    env.reset(seed=seed)
    for _ in range(warmup):
        env.reset()
    t0 = time.perf_counter()
    for _ in range(resets):
        env.reset()
    return (time.perf_counter() - t0) * 1e3 / resets
