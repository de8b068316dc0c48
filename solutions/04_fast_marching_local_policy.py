"""Reference solutions of notebook 04 (fast marching and the local policy).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.planning.exercises`` and compare an answer with the library or with exact
geometry, not with this file.
"""

import math

import numpy as np


def seed_phi(shape, source_ij, r0_cells):
    """Exercise 04.1: the signed distance to the rim of the seed disc (negative inside)."""
    ii, jj = np.mgrid[: shape[0], : shape[1]]
    return np.hypot(ii - source_ij[0], jj - source_ij[1]) - r0_cells


def coarsening_factor(shape, max_cells):
    """Exercise 04.2: the smallest k >= 1 whose coarse box, sides rounded up, fits."""
    if max_cells is None:
        return 1
    h, w = shape
    k = 1
    while math.ceil(h / k) * math.ceil(w / k) > max_cells:
        k += 1
    return k


def pursuit_w(pose, target, v):
    """Exercise 04.3: the yaw rate of the pure-pursuit arc through the target."""
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    err = math.atan2(dy, dx) - pose[2]  # sin() does not need it wrapped
    return 2.0 * v * math.sin(err) / math.hypot(dx, dy)
