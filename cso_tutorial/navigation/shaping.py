"""Potential-based reward shaping (Ng, Harada and Russell, 1999) for the navigation envs.

With a potential ``Phi`` over states, adding ``F = gamma * Phi(s') - Phi(s)`` to every reward
leaves the optimal policies unchanged (for the discount ``gamma`` the agent uses) while giving a
dense learning signal. Here ``Phi(s) = -D(s)``, ``D`` the geodesic distance in metres from the
robot centre to the goal: the length of the shortest path around the obstacles, not the
straight line (which pulls the robot into the wall between it and a goal behind a door).

* The field ``D`` is computed once per episode, at reset (:class:`GeodesicPotential`: Fast
  Marching from the goal on the blocks of the path cells the env's reachability rule uses, about
  1 ms), so a step only reads it (a bilinear interpolation, microseconds).
* On a step that terminates the episode (goal, collision, out of range) ``Phi(s') = 0``, the
  absorbing state's potential the theorem needs in an episodic task: the shaping terms of an
  episode then sum to ``-Phi(s_0)`` whatever the policy does (for ``gamma = 1``; in general
  ``sum_t gamma^t F_t = gamma^T Phi(s_T) - Phi(s_0)``), so the shaping cannot reward crashing
  near the goal. A truncated episode (step limit) keeps ``Phi(s_T)``: it is cut, not ended.
* The term is weighted, ``reward = sparse + weight_t * F``; :class:`PotentialShaping` holds the
  weight and its optional linear annealing to zero over a number of env steps (shaping helps
  early and the sparse task is what is evaluated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..world.floorplan import FloorPlan
from .hospital import NavMasks, geodesic_from


@dataclass(frozen=True)
class PotentialShaping:
    """Weight, discount and annealing of the potential-based shaping term.

    Attributes:
        weight: Weight of ``F`` at the first env step (0 turns shaping off: the reward is the
            sparse reward, bit for bit, and no field is computed).
        gamma: The discount in ``F = gamma * Phi(s') - Phi(s)``; use the agent's own (PPO's
            0.99 by default; Table I's 0.988 for ``ppo_table1``).
        anneal_steps: None (constant weight) or N >= 1: the weight of the env's ``t``-th step
            (``t = 0, 1, ...`` counted over the env's life, across episodes) is
            ``weight * max(0, 1 - t / N)``, exactly 0 from step ``t = N`` on. Each env counts
            its own steps: with ``n`` envs in a VecEnv, a total budget ``T`` anneals over
            ``N = T / n``.

    Raises:
        ValueError: A negative or non-finite weight, gamma outside ``(0, 1]``, or
            ``anneal_steps < 1``.
    """

    weight: float = 0.0
    gamma: float = 0.99
    anneal_steps: int | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.weight) and self.weight >= 0):
            raise ValueError(f"shaping_weight must be a finite number >= 0, got {self.weight}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"shaping_gamma must be in (0, 1], got {self.gamma}")
        if self.anneal_steps is not None and int(self.anneal_steps) < 1:
            raise ValueError(f"shaping_anneal_steps must be None or >= 1, got {self.anneal_steps}")

    @property
    def enabled(self) -> bool:
        """True when the shaping term is ever paid (a positive weight)."""
        return self.weight > 0

    def weight_at(self, step: int) -> float:
        """The weight of the env's ``step``-th step (0-based, see ``anneal_steps``)."""
        if self.anneal_steps is None:
            return float(self.weight)
        return float(self.weight) * max(0.0, 1.0 - int(step) / int(self.anneal_steps))

    def term(self, phi: float, phi_next: float, terminated: bool) -> float:
        """``F = gamma * Phi(s') - Phi(s)``, with ``Phi(s') = 0`` when the step terminates."""
        return self.gamma * (0.0 if terminated else phi_next) - phi


def bilinear(grid: np.ndarray, fi: float, fj: float) -> float:
    """Bilinear interpolation of a finite ``(H, W)`` grid at continuous cell coordinates.

    Cell ``(i, j)``'s centre is at ``(i, j)``, the convention of
    :func:`~cso_tutorial.planning.fmm.world_to_fractional_ij`; points beyond the outer cell
    centres are clamped to the edge (the nearest edge value).
    """
    h, w = grid.shape
    fi = min(max(fi, 0.0), h - 1.0)
    fj = min(max(fj, 0.0), w - 1.0)
    i0, j0 = min(int(fi), max(h - 2, 0)), min(int(fj), max(w - 2, 0))
    i1, j1 = min(i0 + 1, h - 1), min(j0 + 1, w - 1)
    ti, tj = fi - i0, fj - j0
    top = grid[i0, j0] * (1.0 - tj) + grid[i0, j1] * tj
    bottom = grid[i1, j0] * (1.0 - tj) + grid[i1, j1] * tj
    return float(top * (1.0 - ti) + bottom * ti)


class GeodesicPotential:
    """``Phi(x, y) = -D(x, y)``: minus the geodesic distance to the goal in metres, per episode.

    1. ``D`` is the env's own geodesic distance
       (:func:`~cso_tutorial.navigation.hospital.geodesic_from`, the one behind
       ``info["geodesic_distance"]`` and the detour rule): first-order Fast Marching from the goal
       over the 0.2 m blocks holding a cell of the goal's component of cells with clearance
       ``>= PASS_CLEARANCE`` (0.35 m, where the robot body fits). Accurate to about a block.
    2. Blocks it does not reach (next to walls and furniture, tighter than the path clearance,
       or in another component) take the distance of the nearest reached block plus the straight
       distance to it, so ``Phi`` is finite wherever the robot can be.
    3. A point reads the bilinear interpolation of the four surrounding block centres: ``Phi``
       is continuous, so a 0.1 m step changes it smoothly.

    About 1 ms per episode on a hospital plan (the FMM and one distance transform, both on
    blocks).

    Args:
        plan: The episode's plan.
        masks: Its :func:`~cso_tutorial.navigation.hospital.nav_masks`.
        goal: Goal ``(x, y)``, metres, on a path cell.

    Raises:
        ValueError: The goal is not on a path cell.
    """

    def __init__(self, plan: FloorPlan, masks: NavMasks, goal: tuple[float, float]) -> None:
        self.plan = plan
        self.goal = (float(goal[0]), float(goal[1]))
        self.block = plan.resolution * masks.coarse  # metres per block side
        dist = geodesic_from(plan, masks, *self.goal)
        reached = np.isfinite(dist)
        if not reached.all():
            gap, (ii, jj) = ndimage.distance_transform_edt(~reached, return_indices=True)
            dist = dist[ii, jj] + gap * self.block
        self.distance = dist  # (H // coarse, W // coarse) metres, finite everywhere

    def __call__(self, x: float, y: float) -> float:
        """``Phi`` at the world point ``(x, y)`` (metres; <= 0)."""
        (ox, oy), size = self.plan.origin, self.block
        # block (i, j) has its centre at origin + (j + 0.5, i + 0.5) * size, as in geodesic_from
        return -bilinear(self.distance, (y - oy) / size - 0.5, (x - ox) / size - 0.5)


class EuclideanPotential:
    """``Phi(x, y) = -|(x, y) - goal|``: the geodesic distance in an empty room, exactly."""

    def __init__(self, goal: tuple[float, float]) -> None:
        self.goal = (float(goal[0]), float(goal[1]))

    def __call__(self, x: float, y: float) -> float:
        """``Phi`` at the world point ``(x, y)`` (metres; <= 0)."""
        return -math.hypot(self.goal[0] - x, self.goal[1] - y)
