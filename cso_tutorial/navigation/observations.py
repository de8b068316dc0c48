"""Observation options of the navigation study: the previous action, the goal bearing as
(cos, sin) and log lidar ranges, one transform shared by training and
:func:`~cso_tutorial.navigation.load_policy`.

The envs' observation is the paper's: goal distance ``r / 10``, goal bearing ``theta / pi`` and,
in the complex env, 61 lidar ranges ``/ 10``. Three opt-in changes (off by default):

* ``prev_action=True`` appends the action the robot executed on the previous step (the two
  normalised numbers in ``[-1, 1]``, zeros after a reset). A reactive policy sees only the present;
  with its own last command it can keep turning one way, or brake smoothly, instead of dithering.
* ``goal_bearing="cos_sin"`` replaces ``theta / pi`` by ``(cos theta, sin theta)``. The angle
  jumps from +1 to -1 when the goal passes behind the robot, two nearly identical situations at
  opposite ends of the input; the pair is continuous all round.
* ``lidar="log"`` replaces each lidar entry ``range / 10`` by ``ln(range)`` (metres; from
  ``ln 0.08 = -2.53`` to ``ln 10 = 2.30``). On the linear scale the ranges that decide a
  collision (0.25 m) or a pass (a 1 m door) are squeezed into 0.025-0.1 of a [0, 1] input, beside
  walls 8 m away; on the log scale a 0.1 m change at 0.3 m moves the input as much as a 3 m
  change at 9 m. Complex env only (the simplified env has no lidar).

One more option is not a transform but a property of the env the policy acts in: ``guide="map"``
(or ``"map_route"``) records that the model observes the waypoint of the env's map guide
(:mod:`~cso_tutorial.navigation.guide`) in the goal's entries, so it must act in an env built with
the same ``guide`` (:attr:`ObservationOptions.env_kwargs`).

:meth:`ObservationOptions.transform` computes the new observation from the raw one and the
previous action. :class:`NavObservation` applies it in training (a gymnasium wrapper);
:class:`~cso_tutorial.navigation.policy.LoadedPolicy` applies the same function to the raw env's
observations, so a saved model acts on them exactly as it did in training (the options are
stored in the model's card, :func:`~cso_tutorial.navigation.policy.save_policy`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .guide import check_guide

#: Values of ``goal_bearing``: the paper's ``theta / pi``, or ``(cos theta, sin theta)``.
GOAL_BEARINGS = ("angle", "cos_sin")
#: Values of ``lidar``: the paper's ``range / 10``, or ``ln(range)`` with the range in metres.
LIDAR_SCALES = ("linear", "log")
#: The raw observation's lidar scale (``range / LIDAR_SCALE``, metres; the envs' ``R_SCALE``).
LIDAR_SCALE = 10.0


def previous_action(action: Any) -> np.ndarray:
    """The executed action as the observation shows it: two float32 numbers clipped to
    ``[-1, 1]`` (the env clips the same way before it drives)."""
    a = np.asarray(action, dtype=np.float32).reshape(2)
    return np.minimum(np.maximum(a, -1.0), 1.0)  # np.clip's result, without its overhead


@dataclass(frozen=True)
class ObservationOptions:
    """What is added to or changed in the raw env observation (see the module text).

    Attributes:
        prev_action: Append the previous executed action (2 entries).
        goal_bearing: ``"angle"`` (``theta / pi``, the paper's) or ``"cos_sin"`` (2 entries).
        lidar: ``"linear"`` (``range / 10``, the paper's) or ``"log"`` (``ln(range)``).
        guide: ``"none"``, ``"map"`` or ``"map_route"``: the env the model acts in (module
            text); no transform.

    Raises:
        ValueError: ``prev_action`` not a bool, ``goal_bearing`` not in :data:`GOAL_BEARINGS`,
            ``lidar`` not in :data:`LIDAR_SCALES`, or ``guide`` not in
            :data:`~cso_tutorial.navigation.guide.GUIDES`.
    """

    prev_action: bool = False
    goal_bearing: str = "angle"
    lidar: str = "linear"
    guide: str = "none"

    def __post_init__(self) -> None:
        if not isinstance(self.prev_action, bool):
            raise ValueError(f"prev_action must be True or False, got {self.prev_action!r}")
        if self.goal_bearing not in GOAL_BEARINGS:
            raise ValueError(
                f"goal_bearing must be one of {GOAL_BEARINGS}, got {self.goal_bearing!r}"
            )
        if self.lidar not in LIDAR_SCALES:
            raise ValueError(f"lidar must be one of {LIDAR_SCALES}, got {self.lidar!r}")
        check_guide(self.guide)

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments the env the model acts in needs (``{"guide": ...}`` or ``{}``)."""
        return {} if self.guide == "none" else {"guide": self.guide}

    @property
    def identity(self) -> bool:
        """True when the options change nothing (the raw observation is used as it is; the
        ``guide`` is the env's, not a transform)."""
        return not self.prev_action and self.goal_bearing == "angle" and self.lidar == "linear"

    def size(self, raw_size: int) -> int:
        """Entries of the transformed observation for a raw one of ``raw_size`` entries."""
        return raw_size + (self.goal_bearing == "cos_sin") + 2 * self.prev_action

    def transform(self, obs: Any, prev_action: np.ndarray) -> np.ndarray:
        """The transformed float32 observation: ``[r, bearing..., rest..., prev action...]``.

        Args:
            obs: The raw env observation (index 0 ``r / 10``, index 1 ``theta / pi``).
            prev_action: :func:`previous_action` of the last executed action (zeros after a
                reset); ignored unless ``prev_action``.
        """
        obs = np.asarray(obs, dtype=np.float32).ravel()
        if self.identity:
            return obs
        rest = obs[2:]
        if self.lidar == "log" and rest.size:
            rest = np.log(rest * np.float32(LIDAR_SCALE)).astype(np.float32)
        parts = [obs[:2], rest]
        if self.goal_bearing == "cos_sin":
            theta = float(obs[1]) * math.pi
            bearing = np.array([math.cos(theta), math.sin(theta)], dtype=np.float32)
            parts = [obs[:1], bearing, rest]
        if self.prev_action:
            parts.append(np.asarray(prev_action, dtype=np.float32).reshape(2))
        return np.concatenate(parts)

    def space(self, raw: spaces.Box) -> spaces.Box:
        """The observation space of the transformed observation (``raw``: the env's)."""
        low, high = raw.low.astype(np.float32), raw.high.astype(np.float32)
        if self.lidar == "log" and low.size > 2:
            low = np.concatenate([low[:2], np.log(low[2:] * LIDAR_SCALE)]).astype(np.float32)
            high = np.concatenate([high[:2], np.log(high[2:] * LIDAR_SCALE)]).astype(np.float32)
        if self.goal_bearing == "cos_sin":
            low = np.concatenate([low[:1], [-1.0, -1.0], low[2:]]).astype(np.float32)
            high = np.concatenate([high[:1], [1.0, 1.0], high[2:]]).astype(np.float32)
        if self.prev_action:
            low = np.concatenate([low, [-1.0, -1.0]]).astype(np.float32)
            high = np.concatenate([high, [1.0, 1.0]]).astype(np.float32)
        return spaces.Box(low, high, dtype=np.float32)

    def to_dict(self) -> dict[str, Any]:
        """The options as the card stores them (``lidar`` and ``guide`` only when not the
        default, so the cards of models trained before the options existed read the same)."""
        data = {"prev_action": self.prev_action, "goal_bearing": self.goal_bearing}
        if self.lidar != "linear":
            data["lidar"] = self.lidar
        if self.guide != "none":
            data["guide"] = self.guide
        return data

    @classmethod
    def from_dict(cls, data: Any, where: str = "observation") -> ObservationOptions:
        """Options from :meth:`to_dict`'s form; ValueError naming ``where`` otherwise."""
        keys = {"prev_action", "goal_bearing", "lidar", "guide"}
        if not isinstance(data, dict) or set(data) - keys:
            raise ValueError(
                f"{where}: must be an object with 'prev_action', 'goal_bearing' and optionally "
                f"'lidar' and 'guide', got {data!r}"
            )
        try:
            prev = bool_or_raise(data.get("prev_action", False))
            return cls(
                prev,
                data.get("goal_bearing", "angle"),
                data.get("lidar", "linear"),
                data.get("guide", "none"),
            )
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from None


def bool_or_raise(value: Any) -> bool:
    """``value`` if it is a bool; ValueError otherwise (JSON ``0`` is not ``false`` here)."""
    if not isinstance(value, bool):
        raise ValueError(f"prev_action must be true or false, got {value!r}")
    return value


class NavObservation(gym.Wrapper):
    """Apply :class:`ObservationOptions` to a navigation env (training side).

    Keeps the previous executed action (zeros after a reset) and returns
    ``options.transform(obs, previous action)``; rewards, ends and infos pass unchanged.
    """

    def __init__(self, env: gym.Env, options: ObservationOptions) -> None:
        super().__init__(env)
        self.options = options
        self.observation_space = options.space(env.observation_space)
        self._prev = np.zeros(2, dtype=np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._prev = np.zeros(2, dtype=np.float32)
        return self.options.transform(obs, self._prev), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._prev = previous_action(action)
        return self.options.transform(obs, self._prev), reward, terminated, truncated, info
