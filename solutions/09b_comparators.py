"""Reference solution of notebook 09b (the CSO paper's other comparators, side by side).

A plain function for the notebook's exercise; the checker lives in
``cso_tutorial.evaluation.exercises`` and compares an answer with the library, not with this file.
"""

import math


def _order(x, y):
    return "<" if x < y else ">" if x > y else "="


def ordering_agreement(paper, ours):
    """Exercise 09b.1: every pair of rows with a time in ours (not NaN) and a paper time, in the
    order of ``ours``, left out when the paper ties; ``(a, b, paper, ours, agree)``."""
    rows = [r for r in ours if r in paper and math.isfinite(ours[r])]
    pairs = []
    for k, a in enumerate(rows):
        for b in rows[k + 1 :]:
            in_paper = _order(paper[a], paper[b])
            if in_paper == "=":  # a tie in the paper says nothing about order
                continue
            in_ours = _order(ours[a], ours[b])
            pairs.append((a, b, in_paper, in_ours, in_paper == in_ours))
    return pairs
