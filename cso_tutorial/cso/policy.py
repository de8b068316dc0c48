"""The learned CSO global policy behind the exploration policy interface (registry name ``cso``).

:class:`CsoPolicy` loads a checkpoint (default: the shipped one in ``data/checkpoints/cso``) and
picks the frontier slot the GNN actor scores highest among the valid ones (``deterministic``),
or samples one from ``Pi_mask(f | s)``. Only the actor runs: the critic is a training-time
device. ``python -m cso_tutorial explore --policy cso`` uses it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..exploration.policies import GlobalPolicy
from ..settings import data_dir
from .checkpoint import load_agent
from .checkpoint_policy import CheckpointPolicy

#: Where the shipped, pretrained checkpoint lives.
SHIPPED_CHECKPOINT = "checkpoints/cso"


def default_checkpoint() -> Path:
    """The shipped checkpoint folder, ``data/checkpoints/cso``."""
    return data_dir() / SHIPPED_CHECKPOINT


class CsoPolicy(CheckpointPolicy):
    """The learned global policy of a CSO checkpoint.

    Args:
        checkpoint: checkpoint folder (``config.json`` + ``agent.pt``); default the shipped one.
        deterministic: take the most probable valid frontier (True) or sample one.
        seed: seeds the sampling when ``deterministic`` is False.

    Raises: as :class:`~.checkpoint_policy.CheckpointPolicy`.
    """

    name = "cso"
    label = "CSO"
    train_hint = "train one with `python -m cso_tutorial train-cso` or pass checkpoint=..."
    load = staticmethod(load_agent)

    def default_folder(self) -> Path:
        return default_checkpoint()  # read at call time: tests point it elsewhere

    def reset(self) -> None:
        self.generator = torch.Generator().manual_seed(self.seed or 0)

    def select(self, obs: dict, info: dict) -> int:
        mask = np.asarray(obs["action_mask"]).astype(bool)
        if not mask.any():
            raise ValueError("no valid frontier in obs['action_mask']: the episode is over")
        graph_obs = {k: obs[k] for k in ("nodes", "node_mask", "edges", "action_mask")}
        return self.agent.act(graph_obs, self.deterministic, self.generator)


def make_cso_policy(seed: int | None = None, **kwargs) -> CsoPolicy:
    """Registry factory: ``make_policy("cso", seed=..., checkpoint=..., deterministic=...)``."""
    return CsoPolicy(seed=seed, **kwargs)


def observation_after(env, policy: GlobalPolicy, decisions: int, seed: int = 0):
    """Reset ``env`` and let ``policy`` take ``decisions`` global steps (fewer if it ends first).

    Returns:
        ``(obs, info)`` of the state reached: a mid-exploration observation for the notebooks.
    """
    obs, info = env.reset(seed=seed)
    policy.reset()
    for _ in range(decisions):
        if not np.asarray(obs["action_mask"]).any():
            break
        action, _ = policy.act(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return obs, info
