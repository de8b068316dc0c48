"""Self-checking exercises of notebook 05 (greedy exploration; notebook 00 reuses the first).

Each ``check_*`` takes the reader's function, runs it on fixed boundary cases (the ones a near
miss gets wrong: a distance exactly 5 cm above the nearest, an exact tie, a mask that hides the
best row, a threshold met exactly, a curve that never gets there) and on seeded random cases, and
compares it with the library: :class:`~.policies.GreedyDistPolicy`,
:class:`~.policies.GreedyInfoPolicy`, :meth:`~.metrics.EpisodeResult.steps_to` and the reward
constants of :class:`~.env.ExplorationConfig`. It returns a one-line verdict: "... correct on
all N cases", or "... not attempted yet" while the function still raises
``NotImplementedError``. A wrong answer (a wrong value, or an exception) raises
``AssertionError`` naming the first failing case, what the library gives there and the rule it
breaks, in words.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from ..checking import NotAttempted, call_case, not_attempted, passed
from .env import ExplorationConfig
from .metrics import EpisodeResult, Termination
from .observation import valid_distance_mask
from .policies import GlobalPolicy, GreedyDistPolicy, GreedyInfoPolicy

#: Distances at most this far above the nearest valid one are tied (``dist_tol_m``).
TIE_M = 0.05


def _fmt(x: np.ndarray, digits: int = 3) -> list:
    return np.round(np.asarray(x, dtype=float), digits).tolist()


# ------------------------------------------------------------------------ greedy policies
Frontiers = tuple[np.ndarray, np.ndarray, np.ndarray, str]

#: Hand-made cases (distances m, entropies bit m^2, mask) and what each one tests. The 5 cm
#: boundary uses distances whose difference is exactly 0.05 in floating point too.
_FIXED_FRONTIERS = [
    ([2.0, 2.05, 2.5], [1.0, 4.0, 9.0], [1, 1, 1], "a distance exactly 5 cm above the nearest"),
    ([2.0, 2.06, 2.5], [1.0, 4.0, 9.0], [1, 1, 1], "a distance 6 cm above the nearest"),
    ([3.0, 3.03, 3.06], [1.0, 2.0, 8.0], [1, 1, 1], "5 cm from the nearest, not from a neighbour"),
    ([2.0, 2.0, 2.5, 9.0], [1.0, 4.0, 4.0, 5.0], [1, 1, 1, 0], "the tie rules of the notebook"),
    ([2.5, 2.5, 2.5], [3.0, 3.0, 3.0], [1, 1, 1], "an exact tie on both keys"),
    ([4.0, 2.5, 2.5, 2.5], [3.0, 1.0, 3.0, 3.0], [1, 1, 1, 1], "an exact tie, not in row 0"),
    ([1.0, 2.0, 3.0], [9.0, 4.0, 2.0], [0, 1, 1], "the mask hides the nearest and the richest"),
    ([1.0, 2.0, 2.03, 6.0], [7.0, 1.0, 3.0, 2.0], [0, 1, 1, 1], "nearest valid, tied within 5 cm"),
    ([np.inf, 6.0, 2.0, 3.0], [9.0, 5.0, 1.0, 5.0], [0, 0, 1, 1], "an unreachable frontier"),
    ([6.0, 2.0, 6.0, 9.0], [7.0, 1.0, 7.0, 3.0], [1, 1, 1, 0], "equal entropies, different rows"),
    ([9.0, 2.0, 2.5], [2.0, 2.0, 2.0], [1, 1, 1], "equal entropies: the distance decides"),
    ([6.0], [2.0], [1], "a single frontier"),
]


def _tied_both_ways(d: np.ndarray, mask: np.ndarray) -> bool:
    """True when ``d <= d_min + 5 cm`` and ``d - d_min <= 5 cm`` agree on every valid row, so
    that a floating-point rounding never decides a random case."""
    valid = d[mask]
    lo = valid.min()
    return bool(np.array_equal(valid <= lo + TIE_M, valid - lo <= TIE_M))


def _frontier_cases(rng: np.random.Generator, n: int) -> Iterator[Frontiers]:
    """The fixed cases, then ``n`` random ones: distances with ties (a few cm apart),
    unreachable rows, entropies with ties; the env's valid-range mask or any other mask."""
    for d, info, mask, why in _FIXED_FRONTIERS:
        yield np.array(d, float), np.array(info, float), np.array(mask, bool), why
    made = 0
    while made < n:
        k = int(rng.integers(1, 12))
        d = rng.choice([1.0, 1.5, 2.0, 2.5, 6.0, 9.0], size=k)
        d = d + rng.choice([0.0, 0.0, 0.01, 0.03, 0.05, 0.06], size=k)
        d[rng.random(k) < 0.2] = np.inf
        d[rng.integers(k)] = rng.choice([1.0, 2.0])  # at least one reachable
        info = rng.choice([0.5, 2.0, 3.0, 7.0], size=k)
        if rng.random() < 0.5:
            mask, why = valid_distance_mask(d, 4.0), "random case, the env's mask"
        else:
            mask = np.isfinite(d) & (rng.random(k) < 0.6)
            mask[np.flatnonzero(np.isfinite(d))[0]] |= not mask.any()
            why = "random case, any mask"
        if _tied_both_ways(d, mask):
            made += 1
            yield d, info, mask, why


def _is_row(got: Any) -> bool:
    """An integer (a whole float counts too), not a bool."""
    if isinstance(got, bool | np.bool_):
        return False
    if isinstance(got, float | np.floating):
        return float(got).is_integer()
    return isinstance(got, int | np.integer)


def _greedy_hint(policy: GlobalPolicy, d, info, mask, got: int, want: int) -> str:
    """The rule the answer ``got`` breaks, in words."""
    if not (_is_row(got) and 0 <= got < len(d)):
        return f"the answer must be a row index 0 .. {len(d) - 1}"
    got = int(got)
    if not mask[got]:
        return f"row {got} is not valid (its mask entry is 0): only valid rows count"
    if isinstance(policy, GreedyDistPolicy):
        if d[got] > d[mask].min() + TIE_M:
            return (
                f"row {got} is not among the nearest valid frontiers (the smallest distance "
                "over the valid rows, and every distance at most 5 cm above it)"
            )
        if info[got] != info[want]:
            return (
                "distances at most 5 cm above the smallest valid one (exactly 5 cm included) "
                "are tied, and among them the largest entropy wins"
            )
        return "among exact ties, the lowest row wins"
    if info[got] != info[mask].max():
        return f"row {got} does not have the largest entropy among the valid frontiers"
    if d[got] != d[want]:
        return "among equal entropies, the smallest distance wins"
    return "among exact ties, the lowest row wins"


def _check_greedy(fn: Callable, policy: GlobalPolicy, name: str, n: int) -> str:
    cases = list(_frontier_cases(np.random.default_rng(7), n))
    try:
        for d, info, mask, why in cases:
            case = (
                f"distances {_fmt(d, 2)} m, entropies {_fmt(info, 2)}, mask "
                f"{mask.astype(int).tolist()} ({why})"
            )
            f = 64  # pad like the env: the policy reads info and the action mask
            obs = {"action_mask": np.pad(mask, (0, f - len(d))).astype(np.int8)}
            inf = {
                "frontier_distance_m": np.pad(d, (0, f - len(d)), constant_values=np.inf),
                "frontier_info": np.pad(info, (0, f - len(d))),
            }
            want = policy.select(obs, inf)
            got = call_case(fn, case, d.copy(), info.copy(), mask.copy())
            assert _is_row(got) and int(got) == want, (
                f"{case}: got row {got!r}, want row {want}; "
                f"{_greedy_hint(policy, d, info, mask, got, want)}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


def check_greedy_dist(fn: Callable[[np.ndarray, np.ndarray, np.ndarray], int], n: int = 300) -> str:
    """Exercise 05.1 (and 00.2): ``fn(distances, info, mask) -> row``: the valid frontier with the
    smallest distance; distances within 5 cm of the smallest valid one (that boundary included)
    are tied and the largest entropy wins; the lowest row wins exact ties."""
    return _check_greedy(fn, GreedyDistPolicy(), "check_greedy_dist", n)


def check_greedy_info(fn: Callable[[np.ndarray, np.ndarray, np.ndarray], int], n: int = 300) -> str:
    """Exercise 05.2: ``fn(distances, info, mask) -> row``: the valid frontier with the largest
    entropy; ties go to the smallest distance, then to the lowest row."""
    return _check_greedy(fn, GreedyInfoPolicy(), "check_greedy_info", n)


# ------------------------------------------------------------------------ steps to a coverage
Curve = tuple[np.ndarray, np.ndarray, float, str]


def _curve_cases(rng: np.random.Generator, n: int) -> Iterator[Curve]:
    """Fixed cases, then ``n`` random curves: non-decreasing with plateaus, capped at 1, on
    steps that are not the array indices; thresholds met exactly, just missed, or never."""
    step = np.array([0, 3, 5, 6, 10, 14, 15])
    cov = np.array([0.2, 0.4, 0.5, 0.5, 0.5, 0.8, 0.9])
    yield step, cov, 0.5, "the threshold met exactly, then a plateau"
    yield step, cov, 0.45, "steps are not the array indices"
    yield step, cov, 0.95, "a curve that never gets there"
    yield step, cov, 0.9, "met exactly on the last step"
    yield step, cov, 0.1, "met by the first scan"
    yield np.array([0, 1, 2]), np.array([0.9, 0.99, 1.0]), 1.0, "full coverage"
    for _ in range(n):
        t = int(rng.integers(1, 60))
        inc = np.where(rng.random(t) < 0.3, 0.0, rng.uniform(0.0, 0.05, size=t))
        cov = np.minimum(rng.uniform(0.0, 0.3) + np.cumsum(inc), 1.0)
        step = np.concatenate([[0], np.cumsum(rng.integers(1, 4, size=t - 1))])
        k = int(rng.integers(t))
        thr = float(
            rng.choice([0.5, 0.9, 0.95, cov[k], cov[k], np.nextafter(cov[k], 2.0), cov[-1] + 0.01])
        )
        yield step, cov, thr, "random case"


def check_steps_to(fn: Callable[[np.ndarray, np.ndarray, float], int | None], n: int = 100) -> str:
    """Exercise 05.3: ``fn(step, coverage, threshold)``: the first step (a value of ``step``)
    whose coverage is at least ``threshold``, or None if the curve never gets there, as
    :meth:`EpisodeResult.steps_to`."""
    name = "check_steps_to"
    cases = list(_curve_cases(np.random.default_rng(8), n))
    try:
        for step, cov, thr, why in cases:
            case = f"step {step.tolist()}, coverage {_fmt(cov, 4)}, threshold {thr!r} ({why})"
            z = np.zeros(0)
            r = EpisodeResult("p", "m", step, cov, cov, cov, z, z, z, 0.0, Termination.COVERAGE)
            want = r.steps_to(thr)
            got = call_case(fn, case, step.copy(), cov.copy(), thr)
            if want is None:
                hint = "the curve never reaches the threshold: the answer is None"
                assert got is None, f"{case}: got {got!r}, want None; {hint}"
                continue
            hint = (
                "the answer is the first step whose coverage is at least the threshold (a "
                "coverage equal to it counts), given as a value of `step`, not an index"
            )
            assert _is_row(got) and int(got) == want, f"{case}: got {got!r}, want {want}; {hint}"
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


# ------------------------------------------------------------------------------ the reward
def check_reward(fn: Callable[[float, float], float], n: int = 100) -> str:
    """Exercise 05.4: ``fn(new_m2, driven_m) -> reward`` of one global step with the env's
    default constants (:class:`ExplorationConfig`: ``area_reward_per_m2`` per new m^2 explored,
    ``path_cost_per_m`` per metre driven)."""
    name = "check_reward"
    cfg = ExplorationConfig()
    rng = np.random.default_rng(9)
    fixed = [(0.0, 0.0), (10.0, 0.0), (0.0, 5.0), (12.5, 3.2), (1.0, 2.0), (0.3, 6.0)]
    cases = fixed + [(float(rng.uniform(0, 30)), float(rng.uniform(0, 6))) for _ in range(n)]
    try:
        for a, m in cases:
            case = f"{a:.3f} m^2 newly explored, {m:.3f} m driven"
            want = cfg.area_reward_per_m2 * a - cfg.path_cost_per_m * m
            got = call_case(fn, case, a, m)
            assert isinstance(got, int | float | np.integer | np.floating), (
                f"{case}: got {got!r}, want a number"
            )
            assert np.isclose(float(got), want, rtol=1e-9, atol=1e-12), (
                f"{case}: got {got}, want {want:.6g}; new area earns "
                f"ExplorationConfig.area_reward_per_m2 per m^2, driving costs "
                f"ExplorationConfig.path_cost_per_m per metre"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))
