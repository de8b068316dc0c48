"""Reference solutions of notebook 03 (frontiers and frontier-based entropy).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.mapping.exercises`` and compare an answer with the library, not with this file.
"""

import math

import numpy as np
from scipy import ndimage

FREE, OCCUPIED, UNKNOWN = 0, 1, -1  # the cell states of cso_tutorial.world


def entropy(p):
    """Exercise 03.1: binary entropy in bits, 0 at p = 0 and p = 1."""
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(p * np.log2(p) + (1 - p) * np.log2(1 - p))
    return np.nan_to_num(h)  # 0 log 0 = 0


def frontier_cells(states, clearance_cells):
    """Exercise 03.2: free cells with an unknown 4-neighbour and no occupied cell centre within
    ``clearance_cells`` (rim included)."""
    unknown = np.pad(states == UNKNOWN, 1)  # outside the map: not unknown
    near_unknown = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    frontier = (states == FREE) & near_unknown
    if clearance_cells > 0:
        r = int(math.floor(clearance_cells + 1e-9))
        di, dj = np.mgrid[-r : r + 1, -r : r + 1]
        disc = di**2 + dj**2 <= clearance_cells**2 + 1e-9
        frontier &= ~ndimage.binary_dilation(states == OCCUPIED, structure=disc)
    return frontier


def unknown_disc_info(r):
    """Exercise 03.3: I of an all-unknown disc: 1 bit per cell, so the disc's area in m^2."""
    return math.pi * r**2
