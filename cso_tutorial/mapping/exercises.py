"""Self-checking exercises of notebooks 02 (occupancy mapping) and 03 (frontiers and entropy).

Each ``check_*`` takes the reader's function, runs it on fixed cases and compares it with the
library (:class:`~cso_tutorial.mapping.occupancy.OccupancyGrid`,
:func:`~cso_tutorial.mapping.entropy.cell_entropy`,
:func:`~cso_tutorial.mapping.frontiers.frontier_mask`,
:func:`~cso_tutorial.mapping.entropy.frontier_entropy`). It returns a one-line verdict: "...
correct on all N cases", or "... not attempted yet" while the function still raises
``NotImplementedError``; a wrong answer raises ``AssertionError`` naming the first failing case
and what was expected, in words. No checker holds the answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..checking import as_number, not_attempted, passed, run_case
from ..world.floorplan import FREE, OCCUPIED, UNKNOWN, FloorPlan
from ..world.generate import generate_floorplan
from ..world.lidar import LidarScan
from .entropy import cell_entropy, frontier_entropy
from .frontiers import frontier_mask
from .occupancy import OccupancyGrid

LOG_ODDS_CASES = (0.0, -0.3, 1.0, -1.5, -2.0, 0.4, 2.0, 3.0, 3.5)


def check_log_odds_update(fn: Callable[[float, bool], float]) -> str:
    """Exercise 02.1: ``fn(l, hit)`` returns a cell's log-odds after one observation.

    The reference is a real :meth:`OccupancyGrid.integrate` with the default parameters: a beam
    that ends in the cell (``hit=True``) or passes through it (``hit=False``).
    """
    name = "check_log_odds_update"
    cases = [(lo, hit) for lo in LOG_ODDS_CASES for hit in (True, False)]
    ref = OccupancyGrid((1, 1))
    for lo, hit in cases:
        grid = OccupancyGrid((1, 4), 0.05)
        grid.log_odds[0, 2] = lo
        beam_end = 0.1 + 1e-6 if hit else 0.19  # cell 2 is [0.10, 0.15)
        scan = LidarScan(
            np.array([0.0]), np.array([beam_end - 0.025]), np.array([hit]), (0.025, 0.025), 0.0
        )
        grid.integrate(scan)
        expected = float(grid.log_odds[0, 2])
        what = "a hit (the beam ends in the cell)" if hit else "a pass (the beam crosses the cell)"
        case = f"l = {lo}, {what}"
        ok, got = run_case(name, fn, case, lo, hit)
        if not ok:
            return not_attempted(name)
        unclamped = lo + (ref.l_occ if hit else ref.l_free)
        if not ref.l_min <= unclamped <= ref.l_max:
            why = (
                f"the sum leaves the clamps [{ref.l_min}, {ref.l_max}] here, so the result "
                "sits on the nearer clamp"
            )
        else:
            why = (
                "the observation adds the inverse sensor model's log-odds: logit(0.9) for a "
                "hit, logit(0.3) for a pass (unrounded)"
            )
        got = as_number(name, case, got)
        assert np.isclose(got, expected, atol=1e-4), (
            f"{name}: {case}: expected {expected:.4f}, got {got}; {why}"
        )
    return passed(name, len(cases))


def check_probability(fn: Callable[[np.ndarray], np.ndarray]) -> str:
    """Exercise 02.2: ``fn(log_odds)`` returns the occupancy probability, same shape."""
    name = "check_probability"
    grid = OccupancyGrid((3, 5))
    grid.log_odds[...] = np.linspace(-4.0, 4.0, 15).reshape(3, 5)  # holds l = 0
    ok, got = run_case(name, fn, "log-odds -4 .. 4 in a 3 x 5 array", grid.log_odds.copy())
    if not ok:
        return not_attempted(name)
    got = np.asarray(got, dtype=float)
    assert got.shape == grid.shape, (
        f"{name}: expected an array of the input's shape {grid.shape}, got shape {got.shape}"
    )
    want = grid.probability()
    bad = np.flatnonzero(~np.isclose(got, want, atol=1e-6))
    if bad.size:
        k = int(bad[0])
        raise AssertionError(
            f"{name}: at l = {grid.log_odds.flat[k]:.3f} expected p = {want.flat[k]:.4f}, got "
            f"{got.flat[k]:.4f}; p is the inverse of l = log(p / (1 - p)): l = 0 is p = 0.5, "
            "large positive l is p near 1"
        )
    return passed(name, grid.log_odds.size)


def _known_grid(known: np.ndarray, plan: FloorPlan) -> OccupancyGrid:
    grid = OccupancyGrid.for_plan(plan)
    grid.log_odds[known] = grid.l_min
    return grid


def check_coverage(
    fn: Callable[[np.ndarray, np.ndarray], float],
    grid: OccupancyGrid | None = None,
    plan: FloorPlan | None = None,
) -> str:
    """Exercise 02.3: ``fn(known, explorable)`` returns the coverage ratio of two masks.

    Checked on the given grid and plan (default: a small generated plan with its lower half
    known) and on masks made from the plan: nothing known, everything known, only cells outside
    the explorable region known, and every other explorable cell known. The expected values are
    :meth:`OccupancyGrid.coverage`.
    """
    name = "check_coverage"
    if plan is None:
        plan = generate_floorplan("small", 1)
    if grid is None:
        grid = OccupancyGrid.for_plan(plan)
        grid.log_odds[: plan.shape[0] // 2] = grid.l_min
    explorable = plan.reachable
    checker = np.indices(plan.shape).sum(axis=0) % 2 == 0
    cases = [
        ("the given map", grid),
        ("nothing known", _known_grid(np.zeros(plan.shape, bool), plan)),
        ("everything known", _known_grid(np.ones(plan.shape, bool), plan)),
        ("only cells outside the explorable region known", _known_grid(~explorable, plan)),
        ("every other cell known (a checkerboard)", _known_grid(checker, plan)),
    ]
    for label, case_grid in cases:
        known, want = case_grid.known, case_grid.coverage(plan)
        ok, got = run_case(name, fn, label, known.copy(), explorable.copy())
        if not ok:
            return not_attempted(name)
        got = as_number(name, label, got)
        assert np.isclose(got, want, atol=1e-9), (
            f"{name}: {label}: expected {want:.4f}, got {got}; coverage is the share of the "
            "explorable cells that are known (known cells outside the explorable region do not "
            "count)"
        )
    return passed(name, len(cases))


# ------------------------------------------------------------------------------ notebook 03
def check_cell_entropy(fn: Callable[[np.ndarray], np.ndarray]) -> str:
    """Exercise 03.1: ``fn(p)`` returns the binary entropy in bits (0 at p = 0 and 1)."""
    name = "check_cell_entropy"
    p = np.array([0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0, 1e-9])
    ok, got = run_case(name, fn, f"p = {p.tolist()}", p.copy())
    if not ok:
        return not_attempted(name)
    got = np.asarray(got, dtype=float)
    assert got.shape == p.shape, (
        f"{name}: expected an array of the input's shape {p.shape}, got shape {got.shape}"
    )
    want = cell_entropy(p)
    for k in range(p.size):
        if not np.isfinite(got[k]):
            raise AssertionError(
                f"{name}: p = {p[k]}: expected {want[k]:.4g} bits, got {got[k]}; a certain cell "
                "(p = 0 or 1) holds 0 bits: take 0 log 0 as 0"
            )
        if not np.isclose(got[k], want[k], rtol=1e-6, atol=1e-12):
            raise AssertionError(
                f"{name}: p = {p[k]}: expected {want[k]:.4g} bits, got {got[k]:.4g}; the entropy "
                "counts both outcomes (occupied with p, free with 1 - p), in bits (base 2)"
            )
    return passed(name, p.size)


#: Hand-made grids for exercise 03.2 ('.' free, '#' occupied, '?' unknown; top row = highest i)
#: and the clearance (cells) each is checked with.
FRONTIER_CASES = [
    (["?????", "?...?", "?...?", "?????"], 0.0),
    (["#####", "#...?", "#...?", "#####"], 0.0),
    (["?#...", "?#...", "??..."], 0.0),
    (["...", "...", "..."], 0.0),
    (["?....", ".....", "....."], 0.0),  # a free cell touching the unknown one diagonally
    (["??????", "......", "#....."], 1.0),
    (["???????", ".......", ".......", "#......"], 2.0),  # a rim cell exactly 2 cells away
    (["???????", ".......", ".......", ".......", "#......"], 3.0),
    (["??????", "......", "#....."], 1.5),
]


def states_from_rows(rows: list[str]) -> np.ndarray:
    """A cell-state array from strings ('.' FREE, '#' OCCUPIED, '?' UNKNOWN; first = top)."""
    code = {".": FREE, "#": OCCUPIED, "?": UNKNOWN}
    return np.array([[code[c] for c in r] for r in rows[::-1]], dtype=np.int8)


def _random_states(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """A random state array: blobs of unknown and scattered occupied cells in free space."""
    noise = rng.random(shape)
    states = np.full(shape, FREE, dtype=np.int8)
    states[noise < 0.2] = UNKNOWN
    states[noise > 0.95] = OCCUPIED
    return states


def _describe(states: np.ndarray, i: int, j: int, clearance: float) -> str:
    """Facts about one cell that decide whether it is a frontier, in words."""
    h, w = states.shape
    if states[i, j] != FREE:
        what = "unknown" if states[i, j] == UNKNOWN else "occupied"
        return f"it is {what}, not known free"
    four = [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)]
    four = [(a, b) for a, b in four if 0 <= a < h and 0 <= b < w]
    if not any(states[a, b] == UNKNOWN for a, b in four):
        edge = i in (0, h - 1) or j in (0, w - 1)
        return (
            "none of its 4 neighbours (up, down, left, right) is unknown"
            + (" (it lies on the map's edge, and outside the map is not unknown)" if edge else "")
            + (
                "; a diagonal neighbour does not count"
                if any(
                    states[a, b] == UNKNOWN
                    for a in range(max(i - 1, 0), min(i + 2, h))
                    for b in range(max(j - 1, 0), min(j + 2, w))
                )
                else ""
            )
        )
    oi, oj = np.nonzero(states == OCCUPIED)
    nearest = float(np.hypot(oi - i, oj - j).min()) if oi.size else math.inf
    where = "within" if nearest <= clearance + 1e-9 else "beyond"
    return (
        f"it is free with an unknown 4-neighbour, and the nearest occupied cell centre is "
        f"{nearest:.3f} cells away, {where} the clearance of {clearance} cells (Euclidean "
        "distance between cell centres; a cell exactly on the rim is within)"
    )


def check_frontier_cells(fn: Callable[[np.ndarray, float], np.ndarray]) -> str:
    """Exercise 03.2: ``fn(states, clearance_cells)`` returns the frontier mask of a state array:
    free cells with an unknown 4-neighbour and no occupied cell centre within
    ``clearance_cells`` (Euclidean distance between cell centres, rim included).

    The expected masks are :func:`frontier_mask` of ``OccupancyGrid.from_states(states)``, on
    the hand-made :data:`FRONTIER_CASES` and on seeded random maps.
    """
    name = "check_frontier_cells"
    cases = [(states_from_rows(rows), c, rows) for rows, c in FRONTIER_CASES]
    rng = np.random.default_rng(3)
    for clearance in (0.0, 1.0, 1.5, 2.0, 2.5, 3.0):
        cases.append((_random_states(rng, (24, 31)), clearance, None))
    for states, clearance, rows in cases:
        grid = OccupancyGrid.from_states(states, resolution=1.0)
        want = frontier_mask(grid, obstacle_dilation_m=clearance)
        label = f"grid {rows}" if rows else f"random {states.shape[0]} x {states.shape[1]} map"
        case = f"{label}, clearance {clearance} cells"
        ok, got = run_case(name, fn, case, states.copy(), clearance)
        if not ok:
            return not_attempted(name)
        got = np.asarray(got)
        assert got.shape == states.shape, (
            f"{name}: {case}: expected a mask of shape {states.shape}, got {got.shape}"
        )
        got = got.astype(bool)
        wrong = np.argwhere(got != want)
        if len(wrong):
            i, j = (int(v) for v in wrong[0])
            verdict = "be a frontier" if want[i, j] else "not be a frontier"
            shown = (
                f"\nexpected (1 = frontier, top row first)\n{want[::-1].astype(int)}\n"
                f"got\n{got[::-1].astype(int)}"
                if rows
                else ""
            )
            raise AssertionError(
                f"{name}: {case}: {len(wrong)} cells differ; cell (i={i}, j={j}) should "
                f"{verdict}: {_describe(states, i, j, clearance)}{shown}"
            )
    return passed(name, len(cases))


def check_unknown_disc_entropy(fn: Callable[[float], float], resolution: float = 0.05) -> str:
    """Exercise 03.3: ``fn(r_info_m)`` predicts I (bit m^2) at the centre of an unknown map.

    Accepted: the area of the continuous disc to within 0.5 %, or exactly what the library
    measures on its lattice disc.
    """
    name = "check_unknown_disc_entropy"
    radii = [0.5, 0.73, 1.0, 2.0]
    for r in radii:
        grid = OccupancyGrid((200, 200), resolution)
        measured = float(frontier_entropy(grid, np.array([[100, 100]]), r)[0])
        ok, got = run_case(name, fn, f"r_info = {r} m", r)
        if not ok:
            return not_attempted(name)
        got = as_number(name, f"r_info = {r} m", got)
        exact = abs(got - measured) <= 1e-9 * measured
        area = math.pi * r * r
        assert exact or abs(got - area) <= 0.005 * area, (
            f"{name}: r_info = {r} m: the library measures {measured:.4f} bit m^2 on its lattice "
            f"disc, you predicted {got:.4f} ({100 * (got / measured - 1):+.1f} %); every unknown "
            "cell holds 1 bit, so I is the area the disc covers, in m^2"
        )
    return passed(name, len(radii))
