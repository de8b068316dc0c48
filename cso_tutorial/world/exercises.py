"""Self-checking exercises of notebook 01 (world, robots, lidar).

Each ``check_*`` takes the reader's function and runs it on fixed and seeded cases. The expected
values come from the library (:class:`~cso_tutorial.world.lidar.RayCaster`,
:func:`~cso_tutorial.world.mapio.image_to_grid`) or, for the kinematics, from a fine numerical
integration of the equations of motion. It returns a one-line verdict: "... correct on all N
cases", or "... not attempted yet" while the function still raises ``NotImplementedError``; a
wrong answer raises ``AssertionError`` naming the first failing case and what was expected, in
words. No checker holds the answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..checking import as_number, not_attempted, passed, run_case
from .floorplan import FREE, OCCUPIED, UNKNOWN
from .lidar import RayCaster
from .mapio import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH, image_to_grid


def _ray_box_cases(n: int) -> list[tuple[float, float, float, tuple[float, float, float, float]]]:
    """Axis-parallel rays (a direction component exactly 0) first, then seeded random rays."""
    box = (1.0, 1.0, 2.0, 3.0)
    cases = [
        (0.0, 2.0, 0.0, box),  # along +x, inside the y slab: hits the left face
        (0.0, 0.5, 0.0, box),  # along +x, below the box: parallel miss
        (3.0, 2.0, math.pi, box),  # along -x: hits the right face
        (0.0, 2.0, math.pi, box),  # along -x, box behind the ray
        (1.5, 0.0, math.pi / 2, box),  # along +y: hits the bottom face
        (1.5, 4.0, math.pi / 2, box),  # along +y, box behind the ray
        (2.5, 0.0, math.pi / 2, box),  # along +y, beside the box: parallel miss
    ]
    rng = np.random.default_rng(0)
    while len(cases) < n:
        b = (1.0, 1.0, 1.0 + rng.uniform(0.2, 2), 1.0 + rng.uniform(0.2, 2))
        x, y, a = rng.uniform(-2, 5), rng.uniform(-2, 5), rng.uniform(-np.pi, np.pi)
        if b[0] <= x <= b[2] and b[1] <= y <= b[3]:
            continue  # rays starting inside the box are not part of the exercise
        cases.append((float(x), float(y), float(a), tuple(float(v) for v in b)))
    return cases


def check_ray_box(fn: Callable[[float, float, float, tuple], float], n: int = 200) -> str:
    """Exercise 01.1: ``fn(x, y, angle, (xmin, ymin, xmax, ymax))`` is the distance along the ray
    to the box, ``inf`` if the ray misses it (the ray starts outside the box)."""
    name = "check_ray_box"
    cases = _ray_box_cases(n)
    for x, y, a, box in cases:
        want = float(RayCaster(np.array([box])).cast(x, y, np.array([a]), 100.0)[0])
        case = f"ray from ({x:.3f}, {y:.3f}) at {a:.3f} rad towards box {np.round(box, 3).tolist()}"
        ok, got = run_case(name, fn, case, x, y, a, box)
        if not ok:
            return not_attempted(name)
        got = as_number(name, case, got)
        if np.isinf(want):
            assert np.isinf(got), (
                f"{name}: {case}: expected a miss (inf), got {got}; a ray that passes beside "
                "the box, runs parallel to its faces outside it, or points away from it never "
                "reaches it"
            )
        else:
            assert np.isfinite(got) and abs(got - want) <= 1e-9, (
                f"{name}: {case}: expected a hit at {want:.6f} m (where the ray enters the "
                f"box), got {got}"
            )
    return passed(name, len(cases))


# ------------------------------------------------------------------------------- diff_drive
def _integrate_numerically(
    pose: tuple[float, float, float], v: float, w: float, dt: float, steps: int = 512
) -> tuple[float, float, float]:
    """The equations of motion integrated with composite Simpson's rule (``steps`` even): the
    heading is ``theta + w t``, so ``x`` and ``y`` are plain integrals of ``v cos`` and ``v sin``
    (error far below 1e-9 for the checked cases)."""
    x, y, th = pose
    t = np.linspace(0.0, dt, steps + 1)
    weights = np.ones(steps + 1)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    weights *= dt / (3 * steps)
    heading = th + w * t
    return (
        x + float(weights @ (v * np.cos(heading))),
        y + float(weights @ (v * np.sin(heading))),
        th + w * dt,
    )


def _diff_drive_cases() -> list[tuple[tuple[float, float, float], float, float, float]]:
    """Straight lines (``w`` exactly 0), turns on the spot, gentle and sharp arcs both ways."""
    cases = [
        ((0.0, 0.0, 0.0), 1.0, 0.0, 1.0),
        ((1.0, -2.0, 2.5), 0.6, 0.0, 0.5),
        ((-1.5, 0.5, -1.2), 0.3, 0.0, 2.0),
        ((0.5, 0.5, 1.0), 0.0, 0.0, 1.0),
        ((0.0, 0.0, 0.3), 0.0, 1.0, 0.5),  # turn on the spot
        ((0.0, 0.0, 0.0), 1.0, 2.0, 1.0),  # two radians of arc
        ((0.0, 0.0, np.pi / 2), 0.5, -1.5, 1.0),
        ((2.0, 1.0, -0.4), 0.8, 1e-3, 1.0),  # almost straight
    ]
    rng = np.random.default_rng(1)
    for _ in range(40):
        pose = tuple(float(v) for v in (*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)))
        w = float(rng.uniform(0.2, 2.0) * rng.choice([-1.0, 1.0]))
        cases.append((pose, float(rng.uniform(0.1, 1.0)), w, float(rng.uniform(0.1, 1.5))))
    return cases


def check_diff_drive(fn: Callable[[tuple, float, float, float], tuple]) -> str:
    """Exercise 01.2: ``fn(pose, v, w, dt) -> (x, y, theta)`` integrates the diff-drive
    kinematics exactly for constant ``(v, w)`` held ``dt`` seconds (any multiple of 2 pi may be
    added to the heading)."""
    name = "check_diff_drive"
    cases = _diff_drive_cases()
    for pose, v, w, dt in cases:
        want = _integrate_numerically(pose, v, w, dt)
        kind = "straight line, w = 0" if w == 0 else f"arc, w = {w:.3f} rad/s"
        case = f"{kind}: pose {np.round(pose, 3).tolist()}, v = {v:.3f} m/s, dt = {dt:.3f} s"
        ok, got = run_case(name, fn, case, pose, v, w, dt)
        if not ok:
            return not_attempted(name)
        got = np.asarray(got, dtype=float).ravel()
        assert got.shape == (3,), f"{name}: {case}: expected a pose (x, y, theta), got {got}"
        dtheta = math.remainder(float(got[2]) - want[2], 2 * math.pi)
        good = np.all(np.isfinite(got)) and np.allclose(got[:2], want[:2], atol=1e-7)
        if w == 0:
            hint = "with w = 0 the robot drives a straight segment of length v dt"
        else:
            hint = "with w != 0 it drives a circular arc of radius |v / w|, not a straight step"
        assert good and abs(dtheta) < 1e-7, (
            f"{name}: {case}: expected ({want[0]:.5f}, {want[1]:.5f}, {want[2]:.5f}), "
            f"got {np.round(got, 5).tolist()}; {hint}, and the heading turns by w dt"
        )
    return passed(name, len(cases))


# ------------------------------------------------------------------------------ pixel_class
#: Grey levels whose occupancy, computed either as ``(255 - g) / 255`` or as ``1 - g / 255``,
#: is the same float, so thresholds set to exactly that occupancy test the comparison itself.
_AT_OCCUPIED, _AT_FREE = 55, 204
#: ``(occupied_thresh, free_thresh)`` pairs: map_server's defaults, others, and thresholds that
#: some pixels hit exactly.
PIXEL_THRESHOLDS = [
    (DEFAULT_OCCUPIED_THRESH, DEFAULT_FREE_THRESH),
    (0.5, 0.3),
    (0.9, 0.05),
    ((255 - _AT_OCCUPIED) / 255, (255 - _AT_FREE) / 255),
]
_WORDS = {FREE: "free (0)", OCCUPIED: "occupied (1)", UNKNOWN: "unknown (-1)"}


def check_pixel_class(fn: Callable[[int, bool, float, float], int]) -> str:
    """Exercise 01.3: ``fn(grey, negate, occupied_thresh, free_thresh)`` classifies one pixel of
    a trinary map image as map_server does: 0 free, 1 occupied, -1 unknown."""
    name = "check_pixel_class"
    n = 0
    for occ_t, free_t in PIXEL_THRESHOLDS:
        for negate in (False, True):
            greys = np.arange(256, dtype=float)[None, :]
            want_row = image_to_grid(
                greys, negate=negate, occupied_thresh=occ_t, free_thresh=free_t
            )[0]
            for grey in range(256):
                want = int(want_row[grey])
                case = (
                    f"grey {grey}, negate {negate}, occupied_thresh {occ_t:.4f}, "
                    f"free_thresh {free_t:.4f}"
                )
                ok, got = run_case(name, fn, case, grey, negate, occ_t, free_t)
                if not ok:
                    return not_attempted(name)
                n += 1
                got = as_number(name, case, got)
                if got == want:
                    continue
                p = grey / 255 if negate else (255 - grey) / 255
                why = (
                    "the pixel's occupancy equals a threshold exactly: only strictly above "
                    "occupied_thresh is occupied, only strictly below free_thresh is free"
                    if p in (occ_t, free_t)
                    else "use the thresholds passed in, and the occupancy of a grey level as "
                    "map_server defines it (negate flips it)"
                )
                raise AssertionError(
                    f"{name}: {case} (occupancy {p:.4f}): expected {_WORDS[want]}, "
                    f"got {got:g}; {why}"
                )
    return passed(name, n)
