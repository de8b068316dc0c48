"""Self-checking exercises of notebooks 10 and 11 (short-range navigation).

Each ``check_*`` takes the reader's function, runs it on fixed boundary cases (an action at the
edge of the box, a goal straight behind the robot, a distance exactly at the goal radius) and on
seeded random cases, and compares it with the env's own code: :func:`~.actions.denormalise_action`,
:func:`~.goal_observation.goal_range_bearing`, and the outcome and reward rules of
:class:`~.base.ShortRangeNavBase`. It returns a one-line verdict: "... correct on all N cases",
or "... not attempted yet" while the function still raises ``NotImplementedError``. A wrong answer
(a wrong value, or an exception) raises ``AssertionError`` naming the first failing case and the
env's value there, never how to compute it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..checking import NotAttempted, call_case, not_attempted, passed
from .actions import denormalise_action
from .base import ShortRangeNavBase
from .episode import COLLISION_RANGE, Outcome
from .goal_observation import R_SCALE, goal_range_bearing


class _Rules:
    """The env's own outcome and reward rules (``ShortRangeNavBase.judge`` and ``step_reward``),
    applied to a given goal distance instead of a simulated step."""

    judge = ShortRangeNavBase.judge
    step_reward = ShortRangeNavBase.step_reward

    def __init__(self, reward_mode: str) -> None:
        self.reward_mode = reward_mode
        self._dist = math.inf
        self._steps = 0
        self.max_episode_steps = 10**9  # never a timeout here

    def _out_of_range(self) -> bool:
        return False

    def step(self, distance: float, min_range: float, contact: bool, progress: float = 0.0):
        """``(outcome, reward)`` of a step that ends at ``distance`` from the goal."""
        self._dist = distance
        outcome = self.judge(beam_collision=min_range < COLLISION_RANGE, contact=contact)
        return outcome, self.step_reward(outcome, progress=progress)


# ------------------------------------------------------------------------------ notebook 10
def check_denormalise(fn: Callable[[np.ndarray], tuple[float, float]], n: int = 200) -> str:
    """Exercise 10.1: ``fn(action) -> (v, w)``: a normalised action in ``[-1, 1]^2`` to m/s and
    rad/s, as :func:`~.actions.denormalise_action`."""
    name = "check_denormalise"
    rng = np.random.default_rng(0)
    edges = [(-1, -1), (1, 1), (0, 0), (-1, 1), (1, -1), (0.5, -0.25)]
    actions = [np.array(a, dtype=np.float32) for a in edges]
    actions += [rng.uniform(-1, 1, 2).astype(np.float32) for _ in range(n)]
    try:
        for a in actions:
            case = f"action {a.tolist()}"
            want = denormalise_action(a)
            got = call_case(fn, case, a.copy())
            assert np.shape(got) == (2,), f"{case}: want two numbers (v, w), got {got!r}"
            assert np.allclose(np.asarray(got, dtype=float), want, atol=1e-6), (
                f"{case}: got (v, w) = {np.round(np.asarray(got, float), 4).tolist()}, "
                f"want {np.round(want, 4).tolist()}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(actions))


def check_goal_polar(fn: Callable[[tuple, tuple], tuple[float, float]], n: int = 200) -> str:
    """Exercise 10.2: ``fn(pose, goal) -> (r / 10, theta / pi)``: the first two observation
    entries, theta the goal's bearing in the robot frame (counter-clockwise positive) wrapped to
    ``[-pi, pi)``, as :func:`~.goal_observation.goal_range_bearing`."""
    name = "check_goal_polar"
    rng = np.random.default_rng(1)
    fixed = [
        ((0.0, 0.0, 0.0), (3.0, 0.0), "goal straight ahead"),
        ((0.0, 0.0, 0.0), (0.0, 2.0), "goal to the left: positive bearing"),
        ((1.0, 1.0, math.pi / 2), (1.0, 4.0), "the robot faces the goal"),
        ((0.0, 0.0, 0.0), (-3.0, 0.0), "goal straight behind: theta = -pi, not +pi"),
        ((2.0, 2.0, 3.0), (3.0, 1.0), "heading and goal direction more than pi apart"),
        ((5.0, 5.0, -3.0), (4.0, 6.0), "a heading near -pi"),
    ]
    cases = list(fixed)
    for _ in range(n):
        pose = (rng.uniform(0, 20), rng.uniform(0, 20), rng.uniform(-math.pi, math.pi))
        cases.append((pose, (rng.uniform(0, 20), rng.uniform(0, 20)), "random case"))
    try:
        for pose, goal, why in cases:
            case = f"pose {np.round(pose, 3).tolist()}, goal {np.round(goal, 3).tolist()} ({why})"
            r, bearing = goal_range_bearing(pose, goal)
            want = (r / R_SCALE, bearing / math.pi)
            got = call_case(fn, case, pose, goal)
            assert np.shape(got) == (2,), f"{case}: want two numbers, got {got!r}"
            assert np.allclose(np.asarray(got, dtype=float), want, atol=1e-6), (
                f"{case}: got {np.round(np.asarray(got, float), 4).tolist()}, "
                f"want {np.round(want, 4).tolist()}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


def check_sparse_reward(fn: Callable[[float, float, bool], tuple[float, bool]]) -> str:
    """Exercise 10.3: ``fn(distance_to_goal, min_range, contact) -> (reward, terminated)`` of the
    short-range paper's sparse reward, as the env judges a step: a collision (a beam below
    0.25 m, or contact) first, then the goal (closer than 0.4 m)."""
    name = "check_sparse_reward"
    rules = _Rules("sparse")
    cases = [
        (d, m, c)
        for d in (0.1, 0.39, 0.4, 0.41, 5.0)
        for m in (0.1, 0.249, 0.25, 0.251, 3.0)
        for c in (False, True)
    ]
    try:
        for d, m, c in cases:
            case = f"distance {d} m, min range {m} m, contact {c}"
            outcome, reward = rules.step(d, m, c)
            want = (reward, outcome.terminated)
            got = call_case(fn, case, d, m, c)
            assert np.shape(got) == (2,), f"{case}: want (reward, terminated), got {got!r}"
            assert (float(got[0]), bool(got[1])) == want, (
                f"{case}: got {tuple(got)}, want {want} (the env's outcome: {outcome.value})"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


# ------------------------------------------------------------------------------ notebook 11
_TERMINAL_OUTCOME = {1.0: Outcome.SUCCESS, -1.0: Outcome.COLLISION, 0.0: Outcome.TIMEOUT}


def _env_shaped_return(distances: np.ndarray, terminal: float) -> float:
    """The sum of the env's shaped rewards over an episode with goal distances ``d_0 .. d_T``."""
    rules = _Rules("shaped")
    total = 0.0
    for t in range(1, len(distances)):
        outcome = _TERMINAL_OUTCOME[terminal] if t == len(distances) - 1 else Outcome.RUNNING
        total += rules.step_reward(outcome, progress=float(distances[t - 1] - distances[t]))
    return total


def check_shaped_return(fn: Callable[[np.ndarray, float], float], n: int = 100) -> str:
    """Exercise 11.1: ``fn(distances, terminal) -> float``: the undiscounted return of an episode
    of ``reward_mode="shaped"`` with goal distances ``d_0 .. d_T`` (metres, one per step, ``d_0``
    at the reset) and terminal reward ``terminal`` (+1 goal, -1 collision, 0 timeout)."""
    name = "check_shaped_return"
    rng = np.random.default_rng(2)
    fixed = [
        ([5.0, 4.0, 3.0, 0.3], 1.0, "straight to the goal"),
        ([2.0, 3.0, 4.5], -1.0, "driving away, then a collision"),
        ([4.0, 3.0, 5.0, 4.0], 0.0, "a detour, then a timeout"),
        ([6.0, 5.9], 0.0, "one step"),
    ]
    cases = [(np.array(d), t, why) for d, t, why in fixed]
    for _ in range(n):
        d = rng.uniform(0.3, 10, int(rng.integers(2, 50)))
        cases.append((d, float(rng.choice([-1.0, 0.0, 1.0])), "random case"))
    try:
        for d, term, why in cases:
            shown = np.round(d, 2).tolist() if len(d) <= 5 else f"{np.round(d[:4], 2).tolist()}..."
            case = f"{len(d)} distances {shown}, terminal {term:+.0f} ({why})"
            want = _env_shaped_return(d, term)
            got = call_case(fn, case, d.copy(), term)
            assert np.size(got) == 1, f"{case}: want one number, got {got!r}"
            got = float(np.asarray(got, dtype=float).reshape(-1)[0])
            assert np.isclose(got, want, atol=1e-9), f"{case}: got {got:.6f}, want {want:.6f}"
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))
