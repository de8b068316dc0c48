"""The exercise checkers of notebooks 01-04: a stub is "not attempted yet", the reference solution
in ``solutions/`` passes, and typical wrong answers raise ``AssertionError``.

The reference solutions are loaded by path (their file names start with digits); they are not part
of the package, and the package exports no answer.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from scipy import ndimage
from solution_files import load_solution, stub

from cso_tutorial.mapping import exercises as mapping_ex
from cso_tutorial.planning import exercises as planning_ex
from cso_tutorial.planning import traversable_map
from cso_tutorial.world import exercises as world_ex

STEMS = {
    "01": "01_world_robots_lidar",
    "02": "02_occupancy_mapping",
    "03": "03_frontiers_and_entropy",
    "04": "04_fast_marching_local_policy",
}
MODULES = {"01": world_ex, "02": mapping_ex, "03": mapping_ex, "04": planning_ex}
FREE, OCCUPIED, UNKNOWN = 0, 1, -1


SOL = {key: load_solution(stem) for key, stem in STEMS.items()}


# --------------------------------------------------------------------- wrong answers, by hand
def _slab(x, y, angle, box):
    """near and far of the ray against the box (what several wrong answers start from)."""
    d, p = (math.cos(angle), math.sin(angle)), (x, y)
    near, far = -math.inf, math.inf
    for k in (0, 1):
        if d[k] == 0:
            if not box[k] <= p[k] <= box[k + 2]:
                return math.inf, -math.inf
            continue
        t0, t1 = (box[k] - p[k]) / d[k], (box[k + 2] - p[k]) / d[k]
        near, far = max(near, min(t0, t1)), min(far, max(t0, t1))
    return near, far


def ray_box_ignores_behind(x, y, a, box):  # no far >= 0 test: boxes behind the ray are hits
    near, far = _slab(x, y, a, box)
    return max(near, 0.0) if near <= far else math.inf


def ray_box_exit_distance(x, y, a, box):  # returns where the ray leaves the box
    near, far = _slab(x, y, a, box)
    return far if near <= far and far >= 0 else math.inf


def ray_box_never_misses(x, y, a, box):  # no miss test at all
    near, _ = _slab(x, y, a, box)
    return max(near, 0.0) if np.isfinite(near) else 0.0


def ray_box_parallel_is_miss(x, y, a, box):  # a ray parallel to an axis always "misses"
    if math.cos(a) == 0 or math.sin(a) == 0:
        return math.inf
    return SOL["01"].ray_box(x, y, a, box)


def diff_drive_no_straight_branch(pose, v, w, dt):  # divides by w = 0
    x, y, th = pose
    r = v / w
    return (
        x + r * (math.sin(th + w * dt) - math.sin(th)),
        y - r * (math.cos(th + w * dt) - math.cos(th)),
        th + w * dt,
    )


def diff_drive_euler(pose, v, w, dt):  # one Euler step: wrong on every arc
    x, y, th = pose
    return (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th + w * dt)


def diff_drive_y_sign(pose, v, w, dt):  # the arc's y with the wrong sign
    x, y, th = pose
    if w == 0:
        return (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th)
    r = v / w
    return (
        x + r * (math.sin(th + w * dt) - math.sin(th)),
        y + r * (math.cos(th + w * dt) - math.cos(th)),
        th + w * dt,
    )


def diff_drive_heading_kept(pose, v, w, dt):  # the position is right, the heading never turns
    x, y, _ = SOL["01"].diff_drive(pose, v, w, dt)
    return (x, y, pose[2])


def diff_drive_midpoint(pose, v, w, dt):  # a straight chord of length v dt at the mid heading
    x, y, th = pose
    m = th + 0.5 * w * dt
    return (x + v * dt * math.cos(m), y + v * dt * math.sin(m), th + w * dt)


def pixel_default_thresholds(grey, negate, occ_t, free_t):  # ignores the thresholds passed in
    return SOL["01"].pixel_class(grey, negate, 0.65, 0.196)


def pixel_occupied_ge(grey, negate, occ_t, free_t):  # >= where map_server uses >
    p = grey / 255 if negate else (255 - grey) / 255
    return 1 if p >= occ_t else 0 if p < free_t else -1


def pixel_free_le(grey, negate, occ_t, free_t):  # <= where map_server uses <
    p = grey / 255 if negate else (255 - grey) / 255
    return 1 if p > occ_t else 0 if p <= free_t else -1


def pixel_ignores_negate(grey, negate, occ_t, free_t):
    return SOL["01"].pixel_class(grey, False, occ_t, free_t)


def pixel_brightness(grey, negate, occ_t, free_t):  # occupancy as brightness: black reads free
    p = grey / 255
    return 1 if p > occ_t else 0 if p < free_t else -1


L_OCC, L_FREE = math.log(9.0), math.log(0.3 / 0.7)


def update_no_clamp(lo, hit):
    return lo + (L_OCC if hit else L_FREE)


def update_swapped(lo, hit):  # a hit adds the free increment and vice versa
    return float(np.clip(lo + (L_FREE if hit else L_OCC), -2.0, 3.5))


def update_wrong_constant(lo, hit):  # logit(0.7) for a hit
    return float(np.clip(lo + (math.log(0.7 / 0.3) if hit else L_FREE), -2.0, 3.5))


def update_wrong_clamps(lo, hit):  # clamps swapped in magnitude
    return float(np.clip(lo + (L_OCC if hit else L_FREE), -3.5, 2.0))


def coverage_all_known(known, explorable):  # counts known cells outside the explorable region
    return known.sum() / explorable.sum()


def coverage_over_known(known, explorable):  # divides by the known cells
    return (known & explorable).sum() / max(known.sum(), 1)


def coverage_known_fraction(known, explorable):  # the share of the whole grid
    return known.mean()


def coverage_complement(known, explorable):
    return 1 - (known & explorable).sum() / explorable.sum()


def entropy_nan(p):  # nan at p = 0 and p = 1
    with np.errstate(divide="ignore", invalid="ignore"):
        return -(p * np.log2(p) + (1 - p) * np.log2(1 - p))


def entropy_natural_log(p):
    return np.nan_to_num(entropy_nan(p)) * math.log(2)


def entropy_one_term(p):  # only the occupied outcome
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.nan_to_num(-p * np.log2(p))


def entropy_tent(p):  # the right shape at 0, 0.5 and 1 only
    return 1 - np.abs(2 * np.asarray(p) - 1)


def _clear(states, clearance, structure):
    if clearance <= 0:
        return np.ones(states.shape, bool)
    return ~ndimage.binary_dilation(states == OCCUPIED, structure=structure)


def frontier_eight(states, clearance):  # 8-neighbourhood: diagonal unknown cells count
    near = ndimage.binary_dilation(states == UNKNOWN, np.ones((3, 3), bool))
    return (states == FREE) & near & _mask_clearance(states, clearance)


def _mask_clearance(states, clearance):
    r = int(math.floor(clearance + 1e-9))
    di, dj = np.mgrid[-r : r + 1, -r : r + 1]
    return _clear(states, clearance, di**2 + dj**2 <= clearance**2 + 1e-9)


def frontier_edge_unknown(states, clearance):  # outside the map counted as unknown
    unknown = np.pad(states == UNKNOWN, 1, constant_values=True)
    near = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    return (states == FREE) & near & _mask_clearance(states, clearance)


def frontier_square_clearance(states, clearance):  # a square instead of a disc
    r = int(math.floor(clearance + 1e-9))
    base = SOL["03"].frontier_cells(states, 0)
    return base & _clear(states, clearance, np.ones((2 * r + 1, 2 * r + 1), bool))


def frontier_strict_clearance(states, clearance):  # a cell exactly on the rim passes
    r = int(math.floor(clearance + 1e-9))
    di, dj = np.mgrid[-r : r + 1, -r : r + 1]
    base = SOL["03"].frontier_cells(states, 0)
    return base & _clear(states, clearance, di**2 + dj**2 < clearance**2)


def frontier_no_clearance(states, clearance):
    return SOL["03"].frontier_cells(states, 0)


def frontier_roll(states, clearance):  # np.roll wraps the far edge around
    u = states == UNKNOWN
    near = np.roll(u, 1, 0) | np.roll(u, -1, 0) | np.roll(u, 1, 1) | np.roll(u, -1, 1)
    return (states == FREE) & near & _mask_clearance(states, clearance)


def seed_phi_one_cell(shape, s, r0):  # a one-cell seed
    phi = np.ones(shape)
    phi[int(round(s[0])), int(round(s[1]))] = -1.0
    return phi


def seed_phi_flipped(shape, s, r0):
    return -SOL["04"].seed_phi(shape, s, r0)


def seed_phi_swapped_axes(shape, s, r0):  # source read as (j, i)
    return SOL["04"].seed_phi(shape, (s[1], s[0]), r0)


def seed_phi_shifted(shape, s, r0):  # the rim one cell too far out
    return SOL["04"].seed_phi(shape, s, r0) - 1.0


def seed_phi_plus_three(shape, s, r0):
    return SOL["04"].seed_phi(shape, s, r0) + 3.0


def _dilated(free, occ, r, strict=False, square=False):
    rr = int(math.floor(r + 1e-9))
    di, dj = np.mgrid[-rr : rr + 1, -rr : rr + 1]
    if square:
        disc = np.ones_like(di, bool)
    elif strict:
        disc = di**2 + dj**2 < r * r
    else:
        disc = di**2 + dj**2 <= r * r + 1e-9
    if not occ.any():
        return free & ~occ
    return free & ~occ & ~ndimage.binary_dilation(occ, structure=disc)


def traversable_no_extra_cell(free, occ, radius, res):
    return _dilated(free, occ, radius / res)


def traversable_square(free, occ, radius, res):
    return _dilated(free, occ, radius / res + 1, square=True)


def traversable_strict(free, occ, radius, res):
    return _dilated(free, occ, radius / res + 1, strict=True)


def traversable_no_dilation(free, occ, radius, res):
    return free & ~occ


def coarsen_sqrt_only(shape, max_cells):  # the estimate without the check that it fits
    if max_cells is None or shape[0] * shape[1] <= max_cells:
        return 1
    return math.ceil(math.sqrt(shape[0] * shape[1] / max_cells))


def coarsen_floor_division(shape, max_cells):  # drops the partial blocks at the edge
    if max_cells is None:
        return 1
    k = 1
    while (shape[0] // k) * (shape[1] // k) > max_cells:
        k += 1
    return k


def coarsen_strict(shape, max_cells):  # a box exactly at the limit is coarsened
    if max_cells is None:
        return 1
    k = 1
    while math.ceil(shape[0] / k) * math.ceil(shape[1] / k) >= max_cells:
        k += 1
    return k


def coarsen_no_none(shape, max_cells):  # None is not handled
    k = 1
    while math.ceil(shape[0] / k) * math.ceil(shape[1] / k) > max_cells:
        k += 1
    return k


def coarsen_plus_one(shape, max_cells):
    return SOL["04"].coarsening_factor(shape, max_cells) + 1


def pursuit_no_factor_two(pose, target, v):
    return 0.5 * SOL["04"].pursuit_w(pose, target, v)


def pursuit_angle_not_sine(pose, target, v):  # err in place of sin(err)
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    err = math.remainder(math.atan2(dy, dx) - pose[2], 2 * math.pi)
    return 2 * v * err / math.hypot(dx, dy)


def pursuit_sign(pose, target, v):
    return -SOL["04"].pursuit_w(pose, target, v)


def pursuit_over_distance_squared(pose, target, v):
    d = math.hypot(target[0] - pose[0], target[1] - pose[1])
    return SOL["04"].pursuit_w(pose, target, v) / d


def pursuit_straight(pose, target, v):
    return 0.0


# ------------------------------------------------------------------------------ the table
#: (notebook, checker, name of the reference in solutions/ or a library function, wrong answers)
CASES = [
    (
        "01",
        world_ex.check_ray_box,
        "ray_box",
        [
            ray_box_ignores_behind,
            ray_box_exit_distance,
            ray_box_never_misses,
            ray_box_parallel_is_miss,
        ],
    ),
    (
        "01",
        world_ex.check_diff_drive,
        "diff_drive",
        [
            diff_drive_no_straight_branch,
            diff_drive_euler,
            diff_drive_y_sign,
            diff_drive_heading_kept,
            diff_drive_midpoint,
        ],
    ),
    (
        "01",
        world_ex.check_pixel_class,
        "pixel_class",
        [
            pixel_default_thresholds,
            pixel_occupied_ge,
            pixel_free_le,
            pixel_ignores_negate,
            pixel_brightness,
        ],
    ),
    (
        "02",
        mapping_ex.check_log_odds_update,
        "update",
        [update_no_clamp, update_swapped, update_wrong_constant, update_wrong_clamps],
    ),
    (
        "02",
        mapping_ex.check_probability,
        "probability",
        [
            np.exp,
            lambda lo: 1 / (1 + np.exp(lo)),
            lambda lo: (1 / (1 + np.exp(-lo))).ravel(),
            lambda lo: lo / (1 + np.abs(lo)),
        ],
    ),
    (
        "02",
        mapping_ex.check_coverage,
        "coverage",
        [coverage_all_known, coverage_over_known, coverage_known_fraction, coverage_complement],
    ),
    (
        "03",
        mapping_ex.check_cell_entropy,
        "entropy",
        [entropy_nan, entropy_natural_log, entropy_one_term, entropy_tent],
    ),
    (
        "03",
        mapping_ex.check_frontier_cells,
        "frontier_cells",
        [
            frontier_eight,
            frontier_edge_unknown,
            frontier_square_clearance,
            frontier_strict_clearance,
            frontier_no_clearance,
            frontier_roll,
        ],
    ),
    (
        "03",
        mapping_ex.check_unknown_disc_entropy,
        "unknown_disc_info",
        [
            lambda r: 3.2 * r**2,
            lambda r: 3.1 * r**2,
            lambda r: 2 * math.pi * r,
            lambda r: math.pi * (2 * r) ** 2,
            lambda r: math.pi * (r / 0.05) ** 2,
        ],
    ),
    (
        "04",
        planning_ex.check_seed_disc,
        "seed_phi",
        [
            seed_phi_one_cell,
            seed_phi_flipped,
            seed_phi_swapped_axes,
            seed_phi_shifted,
            seed_phi_plus_three,
        ],
    ),
    (
        "04",
        planning_ex.check_traversable,
        traversable_map,
        [
            traversable_no_extra_cell,
            traversable_square,
            traversable_strict,
            traversable_no_dilation,
        ],
    ),
    (
        "04",
        planning_ex.check_coarsen_factor,
        "coarsening_factor",
        [
            coarsen_sqrt_only,
            coarsen_floor_division,
            coarsen_strict,
            coarsen_no_none,
            coarsen_plus_one,
        ],
    ),
    (
        "04",
        planning_ex.check_pure_pursuit,
        "pursuit_w",
        [
            pursuit_no_factor_two,
            pursuit_angle_not_sine,
            pursuit_sign,
            pursuit_over_distance_squared,
            pursuit_straight,
        ],
    ),
]
CHECKERS = [(nb, check, ref) for nb, check, ref, _ in CASES]
WRONG = [
    pytest.param(check, wrong, id=f"{check.__name__}-{getattr(wrong, '__name__', 'lambda')}-{k}")
    for _, check, _, wrongs in CASES
    for k, wrong in enumerate(wrongs)
]


def reference(nb: str, ref):
    return getattr(SOL[nb], ref) if isinstance(ref, str) else ref


@pytest.mark.parametrize("nb, check, ref", CHECKERS, ids=[c.__name__ for _, c, _ in CHECKERS])
def test_stub_is_not_attempted(nb, check, ref):
    verdict = check(stub)
    assert "not attempted yet" in verdict and check.__name__ in verdict


@pytest.mark.parametrize("nb, check, ref", CHECKERS, ids=[c.__name__ for _, c, _ in CHECKERS])
def test_reference_solution_passes(nb, check, ref):
    verdict = check(reference(nb, ref))
    assert "correct on all" in verdict and check.__name__ in verdict


@pytest.mark.parametrize("check, wrong", WRONG)
def test_wrong_answer_is_rejected(check, wrong):
    with pytest.raises(AssertionError) as info:
        check(wrong)
    message = str(info.value)
    assert message.startswith(f"{check.__name__}: "), message  # names the checker and the case
    assert len(message) > len(check.__name__) + 40, message  # and says what went wrong


def test_every_exercise_has_a_checker_and_a_solution():
    for nb, stem in STEMS.items():
        names = {n for n, f in inspect.getmembers(SOL[nb], inspect.isfunction)}
        used = {ref for k, _, ref, _ in CASES if k == nb and isinstance(ref, str)}
        assert used <= names, (stem, used - names)
        assert names <= used, (stem, names - used)  # no solution without a checked exercise


@pytest.mark.parametrize("nb", sorted(STEMS))
def test_solutions_are_not_in_the_package(nb):
    import cso_tutorial.mapping
    import cso_tutorial.planning
    import cso_tutorial.world

    packages = (cso_tutorial.world, cso_tutorial.mapping, cso_tutorial.planning)
    for name, _ in inspect.getmembers(SOL[nb], inspect.isfunction):
        assert not hasattr(MODULES[nb], name), f"{MODULES[nb].__name__} defines {name}"
        for package in packages:
            assert name not in package.__all__, f"{package.__name__} exports {name}"
    for module in {world_ex, mapping_ex, planning_ex}:
        public = [
            n
            for n, f in inspect.getmembers(module, inspect.isfunction)
            if f.__module__ == module.__name__ and not n.startswith("_")
        ]
        assert all(n.startswith("check_") or n == "states_from_rows" for n in public), public


def test_a_crashing_answer_is_a_failed_case_not_an_error():
    def crash(*args):
        raise ValueError("boom")

    with pytest.raises(AssertionError, match="boom"):
        world_ex.check_diff_drive(crash)
    with pytest.raises(AssertionError, match="boom"):
        mapping_ex.check_frontier_cells(crash)


@pytest.mark.parametrize("nb, check, ref", CHECKERS, ids=[c.__name__ for _, c, _ in CHECKERS])
def test_a_missing_return_is_a_failed_case(nb, check, ref):
    with pytest.raises(AssertionError, match=check.__name__):
        check(lambda *args: None)
