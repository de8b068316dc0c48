"""Reference solutions of notebook 02 (occupancy mapping).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.mapping.exercises`` and compare an answer with the library, not with this file.
"""

import math

import numpy as np

L_FREE = math.log(0.3 / 0.7)  # logit(0.3): a beam crossed the cell
L_OCC = math.log(0.9 / 0.1)  # logit(0.9): a beam ended in the cell
L_MIN, L_MAX = -2.0, 3.5  # the grid's clamps


def update(log_odds, hit):
    """Exercise 02.1: a cell's log-odds after one observation, clamped."""
    step = L_OCC if hit else L_FREE
    return float(np.clip(log_odds + step, L_MIN, L_MAX))


def probability(log_odds):
    """Exercise 02.2: occupancy probability of an array of log-odds (the logistic function)."""
    return 1.0 / (1.0 + np.exp(-np.asarray(log_odds, dtype=float)))


def coverage(known, explorable):
    """Exercise 02.3: known explorable cells over explorable cells."""
    return np.count_nonzero(known & explorable) / np.count_nonzero(explorable)
