"""Self-checking exercises of notebooks 00 (the course tour), 09 (evaluation) and 09b (the CSO
paper's other comparators).

Each ``check_*`` takes the reader's function, runs it on fixed boundary cases (an area exactly on
a category edge, a window of one step, an episode that ends long before the others, episodes of
very different lengths, a tie in the paper's Table 1, a policy with no time) and on seeded random
cases, and compares it with the library: :func:`~cso_tutorial.world.floorplan.size_category`,
:func:`~.compare.early_late`, :func:`~.report.mean_curves`, :func:`~.report.planning_table` and
:func:`~.planning_replay.ordering_agreement`. It returns a one-line verdict:
"... correct on all N cases", or "... not attempted yet" while the function still raises
``NotImplementedError``. A wrong answer (a wrong value or shape, or an exception) raises
``AssertionError`` naming the first failing case, what the library gives there and the rule it
breaks, in words. Notebook 00's Greedy-Dist exercise uses notebook 05's checker
(:func:`cso_tutorial.exploration.exercises.check_greedy_dist`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from ..checking import NotAttempted, call_case, not_attempted, passed
from ..world.floorplan import SIZE_CATEGORIES, size_category
from . import planning_replay
from .compare import early_late
from .report import mean_curves, planning_table


def _call(fn: Callable, case: str, *args: Any) -> Any:
    """:func:`~cso_tutorial.checking.call_case` with numpy's and Python's runtime warnings
    silenced (e.g. the mean of an empty slice)."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return call_case(fn, case, *args)


def _fmt(x: Any, digits: int = 4) -> list:
    return np.round(np.asarray(x, dtype=float), digits).tolist()


def _numbers(got: Any, shape: tuple[int, ...]) -> np.ndarray | None:
    """``got`` as a float array of ``shape``, or None if it is not one."""
    try:
        arr = np.asarray(got, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == shape else None


# ------------------------------------------------------------------------------ notebook 00
def check_size_category(fn: Callable[[float], str], n: int = 300) -> str:
    """Exercise 00.1: ``fn(area_m2)`` returns the CSO paper's size category of a traversable area.

    The CSO paper, supplementary section 1.2: small (< 30 m^2), middle (30-100), large
    (100-260), super-large (> 260); a boundary value belongs to the larger category.
    """
    name = "check_size_category"
    edges = [lo for lo, _ in SIZE_CATEGORIES.values()]
    areas = [*edges, *(float(np.nextafter(e, -np.inf)) for e in edges[1:])]
    areas += [float(np.nextafter(e, np.inf)) for e in edges] + [29.5, 99.99, 259.9, 1e4]
    areas += [float(a) for a in np.random.default_rng(0).uniform(0, 600, n)]
    try:
        for area in areas:
            case = f"area {area!r} m^2"
            want = size_category(area)
            got = _call(fn, case, area)
            if got == want:
                continue
            if got not in SIZE_CATEGORIES:
                hint = f"the category names are {', '.join(map(repr, SIZE_CATEGORIES))}"
            elif area in edges:
                hint = "an area exactly on a boundary belongs to the larger category"
            else:
                hint = "see the bounds in the text"
            raise AssertionError(f"{case}: got {got!r}, want {want!r}; {hint}")
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(areas))


# ------------------------------------------------------------------------------ notebook 09
def _jumpy_curve(rng: np.random.Generator, length: int) -> np.ndarray:
    """A non-decreasing coverage curve with a few large jumps, so that neighbouring steps
    differ and a window one step too long or too short changes the mean visibly; it rises by
    0.3 to 0.6 in all and stays below 1, so the late steps differ too."""
    inc = np.where(rng.random(length) < 0.2, rng.uniform(0.5, 1.0, length), 0.0)
    inc += rng.uniform(0.0, 0.05, length)
    inc[0] = 0.0
    rise = np.cumsum(inc) / max(inc.sum(), 1e-9)
    return rng.uniform(0.05, 0.4) + rng.uniform(0.3, 0.6) * rise


def _window(part: float, length: int) -> int:
    """Steps in each window (for the hint only: the expected values come from early_late)."""
    return max(1, int(round(part * length)))


def _gap_cases(rng: np.random.Generator, n: int) -> Iterator[tuple[int, float, str]]:
    """``(length, part, why)``: fixed lengths first, then random ones. A length whose window
    ``part * length`` is a half (x.5) is skipped: how to round a half is not the point here."""
    yield 3, 0.1, "a window shorter than one step still holds one step"
    yield 2, 0.25, "two steps: one early, one late"
    yield 8, 0.25, "the windows hold a quarter of the steps 0 .. H (H + 1 of them)"
    yield 9, 0.25, "2.25 steps round to 2"
    yield 7, 0.25, "1.75 steps round to 2"
    yield 11, 0.1, "1.1 steps round to 1"
    yield 12, 0.5, "half the steps each: early and late meet"
    yield 21, 0.1, "2.1 steps round to 2"
    yield 13, 0.2, "2.6 steps round to 3"
    made = 0
    while made < n:
        length = int(rng.integers(2, 120))
        part = float(rng.choice([0.1, 0.2, 0.25, 0.3, 0.5]))
        if abs(part * length % 1 - 0.5) > 1e-6:
            made += 1
            yield length, part, "random case"


def check_early_late_gap(
    fn: Callable[[np.ndarray, np.ndarray, float], tuple[float, float]], n: int = 100
) -> str:
    """Exercise 09.1: ``fn(cov_a, cov_b, part)``: the early and late gaps of two mean coverage
    curves given at every local step ``0 .. H`` (same length): the mean of ``cov_a - cov_b``
    over the first and over the last ``round(part * (H + 1))`` steps (at least one), as
    :func:`~.compare.early_late`."""
    name = "check_early_late_gap"
    rng = np.random.default_rng(2)
    cases = list(_gap_cases(rng, n))
    try:
        for length, part, why in cases:
            cov_a, cov_b = _jumpy_curve(rng, length), _jumpy_curve(rng, length)
            steps = np.arange(length)
            row = early_late(
                {("a", "c"): (steps, cov_a), ("b", "c"): (steps, cov_b)}, "a", "b", "c", part
            )
            want = (row["early_gap"], row["late_gap"])
            case = f"two curves of {length} steps (H = {length - 1}), part {part} ({why})"
            got = _call(fn, case, cov_a.copy(), cov_b.copy(), part)
            arr = _numbers(got, (2,))
            assert arr is not None, f"{case}: got {got!r}, want a pair (early gap, late gap)"
            k = _window(part, length)
            # early_late rounds to 4 decimals
            assert np.allclose(arr, want, rtol=0.0, atol=6e-5), (
                f"{case}: got {_fmt(arr)}, want {list(want)}; each window holds {k} step"
                f"{'s' if k > 1 else ''} here, the early one from step 0, the late one up to "
                "step H, and the gap is cov_a - cov_b"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


def _episode_cases(rng: np.random.Generator, n: int) -> Iterator[tuple[int, list[np.ndarray], str]]:
    """``(stride, coverages, why)``: episode ``k`` is recorded at steps ``0, stride, ...``."""
    yield 10, [_jumpy_curve(rng, 3), _jumpy_curve(rng, 12)], "one episode ends long before"
    yield 5, [_jumpy_curve(rng, 6)], "a single episode"
    yield 1, [_jumpy_curve(rng, k) for k in (2, 9, 5)], "stride 1, three lengths"
    yield 2, [_jumpy_curve(rng, k) for k in (7, 7, 3, 10)], "stride 2, four episodes"
    for _ in range(n):
        stride = int(rng.choice([1, 2, 5, 10]))
        lengths = rng.integers(2, 30, size=int(rng.integers(2, 6)))
        yield stride, [_jumpy_curve(rng, int(k)) for k in lengths], "random case"


def check_mean_curve(
    fn: Callable[[list[tuple[np.ndarray, np.ndarray]], int], tuple[np.ndarray, np.ndarray]],
    n: int = 50,
) -> str:
    """Exercise 09.2: ``fn(episodes, stride)``: the mean coverage curve of several episodes.

    ``episodes`` is a list of ``(step, coverage)`` arrays (steps ``0, stride, 2 stride, ...``);
    the answer is ``(grid, mean)`` on ``grid = 0, stride, ... , the longest episode's last
    step``, an episode that ended early holding its final coverage (as
    :func:`~.report.mean_curves`).
    """
    name = "check_mean_curve"
    cases = list(_episode_cases(np.random.default_rng(3), n))
    try:
        for stride, covs, why in cases:
            episodes = [(np.arange(len(c)) * stride, c) for c in covs]
            lengths = [len(c) for c in covs]
            # mean_curves samples every 10 steps: recorded every 10 steps, its grid is the
            # episodes' own grid, point for point
            rows = [
                dict(policy="p", category="c", scene=str(k), seed="0", step=str(10 * i), coverage=c)
                for k, cov in enumerate(covs)
                for i, c in enumerate(cov)
            ]
            grid10, want = mean_curves(rows)[("p", "c")]
            grid = grid10 // 10 * stride
            case = f"{len(covs)} episode(s) of {lengths} points every {stride} step(s) ({why})"
            got = _call(fn, case, [(s.copy(), c.copy()) for s, c in episodes], stride)
            try:
                g, m = got
            except (TypeError, ValueError):
                raise AssertionError(f"{case}: got {got!r}, want a pair (grid, mean)") from None
            g = _numbers(g, grid.shape)
            assert g is not None and np.array_equal(g, grid), (
                f"{case}: the grid must be 0, {stride}, ... up to the longest episode's last "
                f"step {int(grid[-1])} ({len(grid)} points); got {np.asarray(got[0]).tolist()}"
            )
            m = _numbers(m, want.shape)
            assert m is not None, f"{case}: the mean must have one value per grid point"
            bad = np.flatnonzero(~np.isclose(m, want, rtol=0.0, atol=1e-9))
            if bad.size:
                i = int(bad[0])
                ended = sum(1 for k in lengths if k - 1 < i)
                hint = (
                    f"{ended} episode(s) ended before it and hold their final coverage"
                    if ended
                    else "every episode is still running there"
                )
                raise AssertionError(
                    f"{case}: at step {int(grid[i])} got {m[i]:.6g}, want {want[i]:.6g} (the mean "
                    f"over all {len(covs)} episodes); {hint}"
                )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


def check_pooled_planning_ms(fn: Callable[[np.ndarray, np.ndarray], float], n: int = 100) -> str:
    """Exercise 09.3: ``fn(decisions, mean_ms)``: the mean planning time per decision of a
    policy over all its episodes, from each episode's decision count and mean (ms), as
    :func:`~.report.planning_table`."""
    name = "check_pooled_planning_ms"
    rng = np.random.default_rng(4)
    fixed = [
        ([12], [7.5], "a single episode"),
        ([1, 199], [40.0, 2.0], "a short and a long episode"),
        ([3, 50, 8], [30.0, 10.0, 30.0], "three episodes"),
        ([20, 20], [4.0, 9.0], "equal decision counts"),
    ]
    cases = [(np.array(d), np.array(m, float), why) for d, m, why in fixed]
    for _ in range(n):
        k = int(rng.integers(2, 10))
        cases.append((rng.integers(1, 200, k), rng.uniform(1, 40, k), "random case"))
    try:
        for decisions, mean_ms, why in cases:
            rows = [
                dict(policy="p", decisions=str(d), mean_planning_ms=str(m), p95_planning_ms="0")
                for d, m in zip(decisions, mean_ms, strict=True)
            ]
            (want,) = planning_table(rows)  # mean_ms rounded to 0.01 ms
            case = f"decisions {decisions.tolist()}, episode means {_fmt(mean_ms, 3)} ms ({why})"
            got = _call(fn, case, decisions.copy(), mean_ms.copy())
            arr = _numbers(got, ())
            assert arr is not None, f"{case}: got {got!r}, want one number (ms)"
            assert abs(float(arr) - want["mean_ms"]) <= 0.006, (
                f"{case}: got {float(arr):.4f}, want {want['mean_ms']} ms; it is the mean over "
                "every decision of the policy, so an episode with more decisions counts more"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


# ------------------------------------------------------------------------------ notebook 09b
def _paper_times(names: list[str]) -> dict[str, float]:
    """The paper's Table 1 time (s) of each of our policies that stands for one of its rows."""
    table, row = planning_replay.PAPER_TABLE1, planning_replay.PAPER_ROW
    return {name: table[row[name]] for name in names if name in row}


#: ``(policies with a paper row, our times in ms, why)``: the fixed cases of the exercise.
_ORDERING_FIXED = (
    (
        ["greedy-dist", "ans", "cso"],
        {"greedy-dist": 0.02, "ans": 3.5, "cso": 2.4},
        "three rows, every pair ordered in the paper",
    ),
    (
        ["greedy-dist", "greedy-info", "cso"],
        {"greedy-dist": 0.02, "greedy-info": 0.03, "cso": 2.4},
        "both greedy policies stand for the paper's one Greedy row: a tie in the paper",
    ),
    (
        ["ans", "ariadne", "cso"],
        {"ans": float("nan"), "ariadne": 3.7, "cso": 2.4},
        "ans has no time in ours (NaN)",
    ),
    (
        ["ariadne", "neural-comapping"],
        {"ariadne": 1.5, "neural-comapping": 1.5},
        "two equal times in ours",
    ),
    (
        ["greedy-info", "rrt-info"],
        {"greedy-info": 0.02, "frontier-cost": 0.03, "rrt-info": 13.2},
        "frontier-cost has no row in the paper",
    ),
    (
        ["cso", "ans", "rrt-info"],
        {"rrt-info": 13.2, "cso": 2.4, "ans": 3.5},
        "ours lists the rows in another order than the paper",
    ),
    (["cso"], {"cso": 2.4}, "a single row: no pair"),
    ([], {}, "no rows at all"),
)


def _ordering_cases(rng: np.random.Generator, n: int) -> Iterator[tuple[dict, dict, str]]:
    """``(paper, ours, why)``: ``paper`` maps a row to the paper's seconds, ``ours`` to our ms."""
    nan = float("nan")
    for names, ours, why in _ORDERING_FIXED:
        yield _paper_times(names), dict(ours), why
    everyone = list(planning_replay.PAPER_ROW)
    yield (
        _paper_times(everyone),
        dict(zip(everyone, [0.02, 0.02, 3.5, 13.2, 3.7, 1.7, 2.5], strict=True)),
        "every row of the paper, greedy twice",
    )
    extra = ["frontier-cost", "random", "oracle"]
    for _ in range(n):
        names = list(rng.permutation(everyone + extra))[: int(rng.integers(0, 11))]
        # times on a coarse grid, so that some are equal; some rows have none (NaN)
        ours = {
            str(k): nan if rng.random() < 0.15 else float(rng.integers(1, 12)) / 4 for k in names
        }
        paper = _paper_times([str(k) for k in rng.permutation(everyone)])
        if rng.random() < 0.3:  # the paper's times need not be Table 1's for the rule to hold
            paper = {k: float(rng.integers(1, 5)) / 100 for k in paper}
        yield paper, ours, "random case"


def _pair_tuples(case: str, got: Any) -> list[tuple]:
    """The reader's pairs as ``(a, b, paper, ours, agree)`` tuples (a
    :class:`~.planning_replay.PairOrder` is read by its fields)."""
    fields = ("a", "b", "paper", "ours", "agree")
    want = "a list of (a, b, paper, ours, agree) tuples"
    if isinstance(got, str | bytes | dict) or not hasattr(got, "__iter__"):
        raise AssertionError(f"{case}: got {got!r}, want {want}")
    out = []
    for item in got:
        if all(hasattr(item, f) for f in fields):
            t = tuple(getattr(item, f) for f in fields)
        elif isinstance(item, tuple | list) and len(item) == len(fields):
            t = tuple(item)
        else:
            raise AssertionError(f"{case}: got the item {item!r}, want {want}")
        if not isinstance(t[4], bool | np.bool_):
            raise AssertionError(
                f"{case}: the item {item!r} has agree = {t[4]!r}; want True or False"
            )
        out.append((str(t[0]), str(t[1]), str(t[2]), str(t[3]), bool(t[4])))
    return out


def _ordering_hint(case: str, paper: dict, ours: dict, got: list, want: list) -> str | None:
    """Why ``got`` differs from ``want`` (None when it does not)."""
    by_pair = {(a, b): (p, o, ok) for a, b, p, o, ok in want}

    def no_time(x: str) -> bool:
        return not np.isfinite(ours.get(x, np.nan))

    for a, b, p, o, ok in got:
        if (a, b) not in by_pair:
            if (b, a) in by_pair:
                why = (
                    f"{b} comes before {a} in ours, so the pair is ({b}, {a}): the pairs follow "
                    "the order of ours"
                )
            elif a not in ours or b not in ours:
                x = a if a not in ours else b
                why = f"{x} is not a row of ours: only rows of ours are paired"
            elif a not in paper or b not in paper:
                x = a if a not in paper else b
                why = f"{x} has no row in the paper, so none of its pairs has a paper order"
            elif no_time(a) or no_time(b):
                x = a if no_time(a) else b
                why = f"{x} has no time in ours ({ours.get(x)!r}): leave its pairs out"
            elif paper[a] == paper[b]:
                why = (
                    f"the paper gives {a} and {b} the same time ({paper[a]} s): a tie in the "
                    "paper says nothing about order, so leave the pair out"
                )
            else:
                why = "it is not a pair of two rows of ours"
            return f"{case}: your answer holds the pair ({a}, {b}), which it should not; {why}"
        wp, wo, wok = by_pair[(a, b)]
        if p != wp:
            return (
                f"{case}: pair ({a}, {b}): paper order {p!r}, want {wp!r} (the paper: {a} "
                f"{paper[a]} s, {b} {paper[b]} s); '<' when a's time is smaller than b's, '>' "
                "when it is larger"
            )
        if o != wo:
            return (
                f"{case}: pair ({a}, {b}): our order {o!r}, want {wo!r} (ours: {a} {ours[a]} ms, "
                f"{b} {ours[b]} ms); '<' when a's time is smaller than b's, '>' when it is larger, "
                "'=' when they are equal"
            )
        if ok != wok:
            return (
                f"{case}: pair ({a}, {b}) with orders {p!r} and {o!r}: agree {ok}, want {wok}; "
                "agree is True exactly when our order is the paper's"
            )
    missing = [(a, b) for a, b, *_ in want if (a, b) not in {(x, y) for x, y, *_ in got}]
    if missing:
        a, b = missing[0]
        return (
            f"{case}: the pair ({a}, {b}) is missing; every pair of rows that have a time in ours "
            f"and different times in the paper counts ({len(want)} pairs here)"
        )
    if len(got) != len(want):
        return f"{case}: {len(got)} pairs, want {len(want)}: a pair appears more than once"
    if got != want:
        return (
            f"{case}: the right pairs in another order; go through the rows in the order of "
            "ours, each row paired with every row after it"
        )
    return None


def check_ordering_agreement(
    fn: Callable[[dict[str, float], dict[str, float]], list], n: int = 200
) -> str:
    """Exercise 09b.1: ``fn(paper, ours)``: which pairs of rows keep the paper's order in ours,
    as :func:`~.planning_replay.ordering_agreement`.

    ``paper`` maps a row to the paper's time (s), ``ours`` a row to our time (ms; NaN: no
    time). The answer lists every pair ``(a, b)`` of rows that are in both, have a finite time
    in ours and different times in the paper, ``a`` before ``b`` in the order of ``ours``, as a
    tuple ``(a, b, paper, ours, agree)``: the two orders (``"<"``, ``">"`` or ``"="``, a against
    b) and whether they are the same.
    """
    name = "check_ordering_agreement"
    cases = list(_ordering_cases(np.random.default_rng(9), n))
    try:
        for paper, ours, why in cases:
            want = [
                (p.a, p.b, p.paper, p.ours, p.agree)
                for p in planning_replay.ordering_agreement(paper, ours)
            ]
            shown = {k: round(v, 3) for k, v in ours.items()}
            case = f"paper {paper}, ours {shown} ({why})"
            got = _pair_tuples(case, _call(fn, case, dict(paper), dict(ours)))
            hint = _ordering_hint(case, paper, ours, got, want)
            if hint:
                raise AssertionError(hint)
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))
