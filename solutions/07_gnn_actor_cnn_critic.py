"""Reference solutions of notebook 07 (the GNN actor and the CNN critic).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.cso.exercises`` and compare an answer with the library, not with this file.
"""

import numpy as np


def conv_side(side, kernel, stride, padding):
    """Exercise 07.1: the output side of a square convolution."""
    return (side + 2 * padding - kernel) // stride + 1


def masked_attention(q, k, node_mask):
    """Exercise 07.2: softmax_j(q_i . k_j / sqrt(d)) over the real nodes j."""
    logits = q @ k.T / np.sqrt(q.shape[1])
    logits[:, ~np.asarray(node_mask, dtype=bool)] = -np.inf
    w = np.exp(logits - logits.max(axis=1, keepdims=True))
    return w / w.sum(axis=1, keepdims=True)
