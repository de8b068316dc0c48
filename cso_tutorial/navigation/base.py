"""The step and reset that both navigation envs share: :class:`ShortRangeNavBase`.

It owns the action, the step (drive for ``DT`` seconds, sense, judge the
:class:`~cso_tutorial.navigation.episode.Outcome`, reward, optional potential-based shaping of
:mod:`~cso_tutorial.navigation.shaping`), the reset (sample an episode, place the robot) and the
rendering; the two envs (:mod:`~cso_tutorial.navigation.complex_env`,
:mod:`~cso_tutorial.navigation.simple_env`) fill in its hooks. Each env keeps one
:class:`~cso_tutorial.world.World` per layout, so ``reset`` only samples poses and moves the robot.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..world.floorplan import FloorPlan
from ..world.sim import World
from .actions import denormalise_action
from .episode import COLLISION_RANGE, GOAL_RADIUS, Episode, Outcome
from .goal_observation import polar_observation
from .shaping import EuclideanPotential, PotentialShaping

REWARD_MODES = ("sparse", "shaped")
#: Shaped reward per metre of progress toward the goal.
PROGRESS_WEIGHT = 0.1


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
        (default: the goal) in 0 and 1 (:func:`~cso_tutorial.navigation.goal_observation.
        polar_observation`); the subclass fills the rest.
        """
        return polar_observation(pose, self.goal if target is None else target, size)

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
