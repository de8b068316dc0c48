"""Reference solutions of notebook 11 (PPO vs A2C for short-range navigation).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.navigation.exercises`` and compare an answer with the env, not with this file.
"""

import numpy as np


def shaped_return(distances, terminal):
    """Exercise 11.1: 0.1 per metre of progress, summed, plus the terminal reward.

    The progress terms telescope: only the first and the last distance matter.
    """
    d = np.asarray(distances, dtype=float)
    return 0.1 * (d[0] - d[-1]) + terminal
