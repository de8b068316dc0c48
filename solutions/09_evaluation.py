"""Reference solutions of notebook 09 (evaluation: the CSO paper's comparisons, reproduced).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.evaluation.exercises`` and compare an answer with the library, not with this file.
"""

import numpy as np


def early_late_gap(cov_a, cov_b, part):
    """Exercise 09.1: the mean of ``cov_a - cov_b`` over the first and the last
    ``round(part * (H + 1))`` steps (at least one) of curves given at steps ``0 .. H``."""
    n = max(1, round(part * len(cov_a)))  # len(cov_a) = H + 1
    gap = np.asarray(cov_a, dtype=float) - np.asarray(cov_b, dtype=float)
    return float(gap[:n].mean()), float(gap[-n:].mean())


def mean_curve(episodes, stride):
    """Exercise 09.2: the mean coverage on ``0, stride, ...`` up to the longest episode's last
    step; ``np.interp`` holds an episode's final value after its last step."""
    grid = np.arange(0, max(int(s[-1]) for s, _ in episodes) + 1, stride)
    return grid, np.mean([np.interp(grid, s, c) for s, c in episodes], axis=0)


def pooled_ms(decisions, mean_ms):
    """Exercise 09.3: the mean over every decision: episode means weighted by their counts."""
    decisions = np.asarray(decisions, dtype=float)
    return float((decisions * np.asarray(mean_ms, dtype=float)).sum() / decisions.sum())
