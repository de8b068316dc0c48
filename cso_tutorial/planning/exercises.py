"""Self-checking exercises of notebook 04 (fast marching and the local policy).

Each ``check_*`` takes the reader's function, runs it on fixed and seeded cases and compares it
with the library (:func:`~cso_tutorial.planning.fmm.traversable_map`,
:func:`~cso_tutorial.planning.fmm.coarsen_factor`) or with exact geometry (straight-line
distances, the arc the robot drives). It returns a one-line verdict: "... correct on all N
cases", or "... not attempted yet" while the function still raises ``NotImplementedError``; a
wrong answer raises ``AssertionError`` naming the first failing case and what was expected, in
words. No checker holds the answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import skfmm

from ..checking import as_number, not_attempted, passed, run_case
from ..world.robots import LIMO
from ..world.sim import wrap_angle
from .fmm import MAX_CELLS, coarsen_factor, traversable_map
from .local_policy import arc_poses


def check_seed_disc(
    fn: Callable[[tuple[int, int], tuple[float, float], float], np.ndarray], n: int = 10
) -> str:
    """Exercise 04.1: ``fn(shape, source_ij, r0_cells) -> phi``, the level-set function of a
    disc seed of radius ``r0_cells`` around a sub-cell source.

    Checked two ways: the sign of ``phi`` (negative inside the disc, positive outside, at cells
    more than half a cell from the rim), and ``skfmm.distance(phi, dx=1) + r0``, which must be
    the straight-line distance from the source to within 5 % beyond 8 cells on an open grid.
    """
    name = "check_seed_disc"
    rng = np.random.default_rng(4)
    for _ in range(n):
        shape = (int(rng.integers(30, 60)), int(rng.integers(30, 60)))
        src = (float(rng.uniform(8, shape[0] - 8)), float(rng.uniform(8, shape[1] - 8)))
        r0 = float(rng.uniform(4.0, 6.0))
        case = f"shape {shape}, source {np.round(src, 3).tolist()}, r0 {r0:.3f} cells"
        ok, phi = run_case(name, fn, case, shape, src, r0)
        if not ok:
            return not_attempted(name)
        phi = np.asarray(phi, dtype=float)
        assert phi.shape == shape, f"{name}: {case}: phi has shape {phi.shape}, want {shape}"
        ii, jj = np.mgrid[: shape[0], : shape[1]]
        exact = np.hypot(ii - src[0], jj - src[1])  # cells from the source (i along axis 0)
        inside, outside = exact < r0 - 0.5, exact > r0 + 0.5
        assert (phi[inside] < 0).all() and (phi[outside] > 0).all(), (
            f"{name}: {case}: phi must be negative inside the seed disc and positive outside "
            f"it; {int((phi[inside] >= 0).sum())} cells well inside are >= 0, "
            f"{int((phi[outside] <= 0).sum())} cells well outside are <= 0 (phi[i, j] belongs "
            "to the cell centred at (i, j); the source is given in (i, j) too)"
        )
        d = skfmm.distance(phi, dx=1.0, order=1) + r0
        far = exact > 8
        rel = np.abs(d[far] - exact[far]) / exact[far]
        assert rel.max() < 0.05, (
            f"{name}: {case}: skfmm.distance(phi) + r0 is up to {rel.max():.1%} off the "
            "straight-line distance beyond 8 cells: the zero contour of phi must be the disc's "
            "rim, r0 cells from the source"
        )
    return f"{passed(name, n)} (distances within 5 %)"


def _traversable_cases(n: int) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """Seeded random maps; the first few have radii that put cell centres exactly on the rim."""
    rng = np.random.default_rng(5)
    exact = [(0.1, 0.05), (0.2, 0.1), (0.25, 0.05), (0.0, 0.05)]  # radius / res is exact
    cases = []
    for k in range(n):
        shape = (int(rng.integers(10, 40)), int(rng.integers(10, 40)))
        occupied = rng.random(shape) < 0.03
        free = ~occupied & (rng.random(shape) < 0.9)
        if k < len(exact):
            radius, res = exact[k]
        else:
            radius, res = float(rng.uniform(0.05, 0.3)), float(rng.choice([0.05, 0.1]))
        cases.append((free, occupied, radius, res))
    return cases


def check_traversable(
    fn: Callable[[np.ndarray, np.ndarray, float, float], np.ndarray], n: int = 20
) -> str:
    """``fn(free, occupied, radius_m, resolution) -> bool``, equal to :func:`traversable_map`:
    free, and no occupied cell centre within ``radius_m + resolution`` of the cell centre (rim
    included). Notebook 04 builds it inline and compares it here."""
    name = "check_traversable"
    cases = _traversable_cases(n)
    for free, occupied, radius, res in cases:
        want = traversable_map(free, occupied, radius, res)
        case = f"{free.shape[0]} x {free.shape[1]} map, radius {radius:.3f} m, {res} m cells"
        ok, got = run_case(name, fn, case, free.copy(), occupied.copy(), radius, res)
        if not ok:
            return not_attempted(name)
        got = np.asarray(got)
        assert got.shape == want.shape, (
            f"{name}: {case}: expected a mask of shape {want.shape}, got {got.shape}"
        )
        got = got.astype(bool)
        wrong = np.argwhere(got != want)
        if len(wrong):
            i, j = (int(v) for v in wrong[0])
            oi, oj = np.nonzero(occupied)
            near = float(np.hypot(oi - i, oj - j).min()) * res if oi.size else math.inf
            raise AssertionError(
                f"{name}: {case}: {len(wrong)} cells differ; cell ({i}, {j}) should "
                f"{'be' if want[i, j] else 'not be'} traversable: it is "
                f"{'free' if free[i, j] else 'not free'}, and the nearest occupied cell centre "
                f"is {near:.4f} m away, against radius_m + resolution = {radius + res:.4f} m "
                "(a centre exactly at that distance counts as too close)"
            )
    return f"{passed(name, len(cases))} (every cell matches traversable_map)"


#: ``(shape, max_cells)`` cases of the coarsening exercise: boxes that fit, boxes exactly at
#: the limit, and boxes where rounding the coarse sides matters.
COARSEN_CASES = [
    ((100, 100), MAX_CELLS),
    ((200, 200), MAX_CELLS),  # exactly at the limit: fits
    ((201, 200), MAX_CELLS),
    ((400, 400), MAX_CELLS),
    ((401, 400), MAX_CELLS),
    ((599, 601), MAX_CELLS),
    ((1, 100_000), MAX_CELLS),
    ((3, 50_001), MAX_CELLS),
    ((37, 41), 100),
    ((64, 64), 64),
    ((10, 10), 1),
    ((480, 480), None),  # no limit: never coarsen
]


def check_coarsen_factor(fn: Callable[[tuple[int, int], int | None], int]) -> str:
    """Exercise 04.2: ``fn(shape, max_cells)`` is the smallest integer ``k >= 1`` such that the
    box coarsened by ``k`` (coarse sides rounded up) has at most ``max_cells`` cells; 1 when
    ``max_cells`` is None. Equal to :func:`coarsen_factor`."""
    name = "check_coarsen_factor"
    for shape, max_cells in COARSEN_CASES:
        want = coarsen_factor(shape, max_cells)
        case = f"shape {shape}, max_cells {max_cells}"
        ok, got = run_case(name, fn, case, shape, max_cells)
        if not ok:
            return not_attempted(name)
        got = as_number(name, case, got)
        if got == want:
            continue
        if max_cells is None:
            why = "max_cells None means no limit: the box is never coarsened"
        elif not (math.isfinite(got) and got == int(got) and got >= 1):
            why = "the factor is a whole number k >= 1"
        else:
            k = int(got)
            sides = (-(-shape[0] // k), -(-shape[1] // k))
            fits = sides[0] * sides[1] <= max_cells
            why = (
                f"with k = {k} the coarse box is {sides[0]} x {sides[1]} = "
                f"{sides[0] * sides[1]} cells (a partial block at the edge is a whole coarse "
                f"cell), which {'fits, but a smaller k fits too' if fits else 'does not fit'}"
            )
        raise AssertionError(f"{name}: {case}: expected {want}, got {got:g}; {why}")
    return passed(name, len(COARSEN_CASES))


def check_pure_pursuit(
    fn: Callable[[tuple[float, float, float], tuple[float, float], float], float], n: int = 200
) -> str:
    """Exercise 04.3: ``fn(pose, target, v) -> w``: the yaw rate whose arc at speed ``v``, tangent
    to the heading, passes through the target. Checked geometrically: driving the arc for the
    time it takes to cover its length must end on the target."""
    name = "check_pure_pursuit"
    rng = np.random.default_rng(6)
    for k in range(n):
        pose = (
            float(rng.uniform(-5, 5)),
            float(rng.uniform(-5, 5)),
            float(rng.uniform(-np.pi, np.pi)),
        )
        err = 0.0 if k == 0 else float(rng.uniform(-1.2, 1.2))  # the first target dead ahead
        dist = float(rng.uniform(0.1, 1.0))
        a = pose[2] + err
        target = (pose[0] + dist * math.cos(a), pose[1] + dist * math.sin(a))
        v = float(rng.uniform(0.2, LIMO.v_max))
        case = (
            f"pose {np.round(pose, 3).tolist()}, target {np.round(target, 3).tolist()}, "
            f"v {v:.2f} m/s"
        )
        ok, w = run_case(name, fn, case, pose, target, v)
        if not ok:
            return not_attempted(name)
        w = as_number(name, case, w)
        turn = 2 * float(wrap_angle(math.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]))
        length = dist if abs(turn) < 1e-9 else dist * turn / (2 * math.sin(turn / 2))
        end = arc_poses(pose, v, w, length / v, 1)[0] if np.isfinite(w) else (np.nan, np.nan)
        gap = math.hypot(end[0] - target[0], end[1] - target[1])
        assert gap < 1e-6, (
            f"{name}: {case}: the arc misses the target by {gap:.3f} m (w = {w:.3f} rad/s): "
            "the robot's circle at (v, w), tangent to its heading (w > 0 turns left), must pass "
            "through the target (the pure-pursuit curvature of the Background)"
        )
    return f"{passed(name, n)} (all arcs end on their target)"
