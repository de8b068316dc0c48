"""Reference solutions of notebook 06 (the exploration graph and the action masks).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.cso.exercises`` and compare an answer with the library, not with this file.
"""

import numpy as np


def valid_mask(distances_m, delta_m):
    """Exercise 06.1: reachable frontiers within ``delta_m`` of the nearest reachable one."""
    d = np.asarray(distances_m, dtype=float)
    reachable = np.isfinite(d) & (d < 1000.0)  # the env marks unreachable frontiers with 1000 m
    if not reachable.any():
        return reachable
    return reachable & (d <= d[reachable].min() + delta_m)


def masked_softmax(logits, mask):
    """Exercise 06.2: softmax over the valid entries, exactly 0 elsewhere."""
    mask = np.asarray(mask, dtype=bool)
    z = np.where(mask, logits, -np.inf)
    e = np.exp(z - z[mask].max())  # shift by the largest valid score: no overflow
    return e / e.sum()
