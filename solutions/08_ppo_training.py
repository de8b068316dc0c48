"""Reference solutions of notebook 08 (PPO from scratch).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.cso.exercises`` and compare an answer with the library, not with this file.
"""

import numpy as np


def gae(rewards, values, dones, next_value, gamma, lam):
    """Exercise 08.1: GAE advantages as a reversed loop."""
    adv = np.zeros(len(rewards))
    last = 0.0
    for t in reversed(range(len(rewards))):
        nxt = next_value if t == len(rewards) - 1 else values[t + 1]
        not_done = 1.0 - dones[t]
        delta = rewards[t] + gamma * nxt * not_done - values[t]
        last = delta + gamma * lam * not_done * last
        adv[t] = last
    return adv


def clipped_surrogate_loss(ratio, adv, eps):
    """Exercise 08.2: the negated clipped surrogate, averaged over the batch."""
    return float(np.mean(np.maximum(-adv * ratio, -adv * np.clip(ratio, 1 - eps, 1 + eps))))
