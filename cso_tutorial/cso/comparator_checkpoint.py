"""A learned comparator's checkpoint: :func:`~.checkpoint.save_checkpoint`'s format plus a
``"kind"`` field, so that a checkpoint of one policy is never loaded as another's.

:func:`load_comparator` reads it back with ``torch.load(..., weights_only=True)`` (no pickled
code runs) and checks the kind, the weights' SHA-256 against ``config.json``, and that the
weights fit the stored architecture and are finite.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from .checkpoint import AGENT_FILE, CONFIG_FILE, check_finite, read_config, torch_load
from .checkpoint import save_checkpoint as _save_checkpoint


def save_comparator(folder: str | Path, agent: nn.Module, kind: str, extra: dict | None = None):
    """:func:`~.checkpoint.save_checkpoint` of ``agent`` with ``"kind": kind`` in its
    ``config.json``."""
    return _save_checkpoint(folder, agent, {**(extra or {}), "kind": kind})


def load_comparator(folder: str | Path, kind: str, agent_cls, config_cls) -> tuple[nn.Module, dict]:
    """The agent of a comparator checkpoint folder, in eval mode, and its ``config.json``.

    Args:
        folder: checkpoint folder (``config.json`` + ``agent.pt``).
        kind: the ``"kind"`` the folder's ``config.json`` must hold.
        agent_cls: builds the agent from a config (``agent_cls(config)``).
        config_cls: its config class, with ``from_dict``.

    Raises:
        FileNotFoundError: ``config.json`` or ``agent.pt`` is missing.
        ValueError: the checkpoint is of another kind, a file is corrupt, ``agent.pt`` is not the
            file ``config.json`` was saved with, or the weights do not fit the architecture or
            hold NaN/inf.
    """
    folder = Path(folder)
    config = read_config(folder)
    if config.get("kind") != kind:
        raise ValueError(
            f"{folder / CONFIG_FILE}: field 'kind' must be {kind!r}, got {config.get('kind')!r} "
            "(a checkpoint of another policy)"
        )
    path = folder / AGENT_FILE
    state, digest = torch_load(path)
    if config.get("agent_sha256") not in (None, digest):
        raise ValueError(
            f"{path} is not the file {folder / CONFIG_FILE} was saved with (its SHA-256 differs "
            "from field 'agent_sha256')"
        )
    try:
        agent = agent_cls(config_cls.from_dict(config.get("agent")))
    except (ValueError, TypeError, AttributeError, KeyError) as err:
        raise ValueError(
            f"{folder / CONFIG_FILE}: field 'agent' is not an agent config: {err}"
        ) from err
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{path}: expected a state dict of tensors, got {type(state).__name__}")
    check_finite(state, path)
    try:
        agent.load_state_dict(state)
    except RuntimeError as err:
        detail = " ".join(line.strip() for line in str(err).splitlines()[:3])
        raise ValueError(f"{path}: weights do not match the architecture: {detail}") from err
    agent.eval()
    return agent, config
