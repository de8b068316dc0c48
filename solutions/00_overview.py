"""Reference solutions of notebook 00 (a ten-minute tour of the course).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.evaluation.exercises`` and ``cso_tutorial.exploration.exercises`` and compare an
answer with the library, not with this file.
"""

import numpy as np


def size_category(area_m2):
    """Exercise 00.1: the CSO paper's size category; a boundary value goes to the larger one."""
    for name, upper in (("small", 30.0), ("middle", 100.0), ("large", 260.0)):
        if area_m2 < upper:
            return name
    return "super-large"


def greedy_dist(distance_m, info, valid, tie_m=0.05):
    """Exercise 00.2: Greedy-Dist's row: the nearest valid frontier, distances at most
    ``tie_m`` above the nearest tied, the largest entropy among them, then the lowest row."""
    rows = np.flatnonzero(valid)
    nearest = rows[distance_m[rows] <= distance_m[rows].min() + tie_m]
    return int(nearest[np.argmax(info[nearest])])  # argmax: the first (lowest) row on ties
