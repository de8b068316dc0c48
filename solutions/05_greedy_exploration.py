"""Reference solutions of notebook 05 (greedy exploration: the two-stage loop).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.exploration.exercises`` and compare an answer with the library, not with this file.
"""

import numpy as np

AREA_REWARD_PER_M2 = 0.02  # the env's default reward per m^2 of newly explored area
PATH_COST_PER_M = 0.01  # and its cost per metre driven


def my_greedy_dist(dist, info, mask, tol=0.05):
    """Exercise 05.1: the nearest valid frontier; distances at most ``tol`` above the nearest
    are tied and the largest entropy wins, then the lowest row."""
    rows = np.flatnonzero(mask)
    near = rows[dist[rows] <= dist[rows].min() + tol]
    return int(near[np.argmax(info[near])])  # argmax takes the first (lowest) row on ties


def my_greedy_info(dist, info, mask):
    """Exercise 05.2: the valid frontier with the largest entropy; ties to the smallest
    distance, then the lowest row."""
    rows = np.flatnonzero(mask)
    best = rows[info[rows] == info[rows].max()]
    return int(best[np.argmin(dist[best])])  # argmin takes the first (lowest) row on ties


def my_steps_to(step, coverage, threshold):
    """Exercise 05.3: the first step whose coverage is at least ``threshold``; None if never."""
    hit = np.flatnonzero(coverage >= threshold)
    return int(step[hit[0]]) if hit.size else None


def my_reward(new_m2, driven_m):
    """Exercise 05.4: the reward of one global step: new area earns, driving costs."""
    return AREA_REWARD_PER_M2 * new_m2 - PATH_COST_PER_M * driven_m
