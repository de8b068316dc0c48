"""Global policies for the exploration env, behind one interface, and a name -> factory registry.

Every policy maps ``(observation, info)`` of :class:`~.env.ExplorationEnv` to a frontier row and
measures how long that took (:meth:`GlobalPolicy.act`). The heuristic ones read the float64
frontier arrays of ``info`` (``frontier_distance_m``, ``frontier_info``, ``frontier_size_m``)
and the shared valid-distance-range mask ``obs["action_mask"]``:

* **Random**: a uniformly random valid frontier.
* **Greedy-Dist** (a baseline of the CSO paper): the valid frontier with the smallest geodesic
  distance; ties go to the largest frontier-based entropy.
* **Greedy-Info** (a baseline of the CSO paper): the valid frontier with the largest entropy;
  ties go to the smallest distance.
* **Nearest-frontier cost** (ROS explore_lite): every *reachable* frontier (no valid-range mask)
  scored ``potential_scale * D - gain_scale * size``, lowest cost wins; explore_lite's defaults
  3 and 1 (it uses the straight-line distance, here the geodesic one).
* **RRT-Info** (:mod:`.rrt`, lazy; UPEN, Georgakis et al., ICRA 2022, with its occupancy-predictor
  ensemble replaced by information gain): an RRT in the known free space, the path with the best
  ``gain - length_cost * length`` mapped to the nearest valid frontier row.

Ties: two distances within ``dist_tol_m`` (default one 5 cm cell, about FMM's own error) count
as equal, two entropies within ``info_tol`` bit m^2 as well; among exact ties the lowest row wins.

Registry: :data:`POLICIES` maps a name to a factory ``f(seed=None, **kwargs) -> GlobalPolicy``,
or to a dotted path ``"package.module:factory"`` imported on first use. Code that imports this
module adds its policy with :func:`register_policy`; an installed package adds one without being
imported, through the entry-point group :data:`ENTRY_POINT_GROUP` (the learned CSO policy is
registered that way in ``pyproject.toml``, so this package never names the ``cso`` package above
it).
"""

from __future__ import annotations

import importlib
import math
import time
from collections.abc import Callable
from importlib.metadata import entry_points

import numpy as np


class GlobalPolicy:
    """Picks a frontier row from an exploration observation and its info dict."""

    #: Registry name.
    name: str = "policy"
    #: True if :meth:`select` reads ``obs["map"]`` (the env then builds the critic channels,
    #: about 15 ms per decision); the heuristics and the CSO actor do not.
    needs_map: bool = False

    def __init__(self) -> None:
        self.planning_ms: list[float] = []

    def reset(self) -> None:
        """Forget per-episode state (the timings are kept)."""

    def select(self, obs: dict, info: dict) -> int:
        """The frontier row to go to (subclasses implement it)."""
        raise NotImplementedError(f"{type(self).__name__}.select")

    def act(self, obs: dict, info: dict) -> tuple[int, float]:
        """:meth:`select`, timed: ``(action, selection time in ms)`` (also appended to
        :attr:`planning_ms`)."""
        t0 = time.perf_counter()
        action = int(self.select(obs, info))
        ms = (time.perf_counter() - t0) * 1e3
        self.planning_ms.append(ms)
        return action, ms


def finite_nonnegative(name: str, value) -> float:
    """``value`` as a float if it is a finite real number >= 0, else a ValueError naming
    ``name`` (a bool, a str, ``nan`` and ``inf`` are rejected)."""
    real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    if not (real and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def valid_actions(obs: dict) -> np.ndarray:
    """The boolean action mask of ``obs``; a ValueError when no frontier is valid."""
    mask = np.asarray(obs["action_mask"]).astype(bool)
    if not mask.any():
        raise ValueError("no valid frontier in obs['action_mask']: the episode is over")
    return mask


def best_with_ties(
    primary: np.ndarray, secondary: np.ndarray, valid: np.ndarray, tol_primary: float
) -> int:
    """Row minimising ``primary`` among ``valid``; rows within ``tol_primary`` of the best are
    tied and the one with the smallest ``secondary`` among them wins (lowest row on ties)."""
    rows = np.flatnonzero(valid)
    p = primary[rows]
    tied = rows[p <= p.min() + tol_primary]
    s = secondary[tied]
    return int(tied[np.flatnonzero(s == s.min())[0]])


class RandomPolicy(GlobalPolicy):
    """A uniformly random valid frontier, from a seeded generator."""

    name = "random"

    def __init__(self, seed: int | None = None) -> None:
        super().__init__()
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def select(self, obs: dict, info: dict) -> int:
        return int(self.rng.choice(np.flatnonzero(valid_actions(obs))))


class _GreedyPolicy(GlobalPolicy):
    """Shared part of the greedy pair: the best valid row by one key, ties by the other."""

    tol_name = "tol"

    def __init__(self, tol: float, seed: int | None = None) -> None:
        super().__init__()
        self.tol = finite_nonnegative(self.tol_name, tol)

    def keys(self, d: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(primary, secondary) keys, both minimised."""
        raise NotImplementedError

    def select(self, obs: dict, info: dict) -> int:
        d = np.asarray(info["frontier_distance_m"], float)
        i = np.asarray(info["frontier_info"], float)
        primary, secondary = self.keys(d, i)
        return best_with_ties(primary, secondary, valid_actions(obs), self.tol)


class GreedyDistPolicy(_GreedyPolicy):
    """The nearest valid frontier (geodesic); ties (within ``dist_tol_m``) to the largest
    entropy."""

    name = "greedy-dist"
    tol_name = "dist_tol_m"

    def __init__(self, dist_tol_m: float = 0.05, seed: int | None = None) -> None:
        super().__init__(dist_tol_m)

    def keys(self, d, i):
        return d, -i


class GreedyInfoPolicy(_GreedyPolicy):
    """The valid frontier with the largest entropy; ties (within ``info_tol`` bit m^2) to the
    smallest distance."""

    name = "greedy-info"
    tol_name = "info_tol"

    def __init__(self, info_tol: float = 1e-9, seed: int | None = None) -> None:
        super().__init__(info_tol)

    def keys(self, d, i):
        return -i, d


class NearestFrontierCostPolicy(GlobalPolicy):
    """explore_lite's frontier cost ``potential_scale * D - gain_scale * size`` over every
    reachable frontier (the valid-range mask is not applied: explore_lite has none)."""

    name = "frontier-cost"

    def __init__(
        self, potential_scale: float = 3.0, gain_scale: float = 1.0, seed: int | None = None
    ) -> None:
        super().__init__()
        self.potential_scale = finite_nonnegative("potential_scale", potential_scale)
        self.gain_scale = finite_nonnegative("gain_scale", gain_scale)

    def select(self, obs: dict, info: dict) -> int:
        valid_actions(obs)
        d = np.asarray(info["frontier_distance_m"], float)
        size = np.asarray(info["frontier_size_m"], float)
        reachable = np.isfinite(d)
        cost = np.where(
            reachable,
            self.potential_scale * np.where(reachable, d, 0.0) - self.gain_scale * size,
            np.inf,
        )
        return int(np.argmin(cost))


#: name -> factory ``f(seed=None, **kwargs) -> GlobalPolicy``, or a lazy ``"module:factory"``.
POLICIES: dict[str, Callable[..., GlobalPolicy] | str] = {
    "greedy-dist": GreedyDistPolicy,
    "greedy-info": GreedyInfoPolicy,
    "random": RandomPolicy,
    "frontier-cost": NearestFrontierCostPolicy,
    # Privileged: reads the ground truth (a ceiling, never a baseline); lazy, as it imports the env.
    "oracle": "cso_tutorial.exploration.oracle:make_oracle_policy",
    "rrt-info": "cso_tutorial.exploration.rrt:make_rrt_policy",
}
#: Entry-point group of installed policy plugins (``name = "module:factory"``).
ENTRY_POINT_GROUP = "cso_tutorial.policies"
# Installed plugins join the registry as lazy paths: nothing of theirs is imported yet.
for _ep in entry_points(group=ENTRY_POINT_GROUP):
    POLICIES.setdefault(_ep.name, _ep.value)


def register_policy(name: str, factory: Callable[..., GlobalPolicy] | str) -> None:
    """Add (or replace) a policy factory under ``name``.

    Args:
        name: Registry key, e.g. ``"cso"``.
        factory: ``f(seed=None, **kwargs) -> GlobalPolicy``, or ``"package.module:attr"`` to
            import on first use.
    """
    if not name or not isinstance(name, str):
        raise ValueError(f"policy name must be a non-empty string, got {name!r}")
    if not (callable(factory) or (isinstance(factory, str) and ":" in factory)):
        raise ValueError(
            f"policy factory for {name!r} must be callable or 'module:attr', got {factory!r}"
        )
    POLICIES[name] = factory


def policy_names() -> list[str]:
    """Registered policy names (built-in, registered in code and installed plugins), sorted."""
    return sorted(POLICIES)


def check_policy_name(name: str) -> str:
    """``name`` if registered, else ValueError listing the allowed names."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; allowed: {', '.join(policy_names())}")
    return name


def make_policy(name: str, seed: int | None = None, **kwargs) -> GlobalPolicy:
    """Build a registered policy by name."""
    factory = POLICIES[check_policy_name(name)]
    if isinstance(factory, str):
        module, attr = factory.split(":", 1)
        factory = getattr(importlib.import_module(module), attr)
    return factory(seed=seed, **kwargs)
