"""Checkpoints of the CSO agent: ``torch.save`` of state dicts plus a JSON of the config.

A checkpoint is a folder:

- ``config.json``: ``{"format": 1, "agent": CsoAgentConfig.to_dict(), "agent_sha256": ...,
  ...extra}`` (the extra keys hold the training config, the command that made it, counters);
- ``agent.pt``: the agent's ``state_dict()``;
- ``train_state.pt`` (optional, for ``--resume``): the optimiser and torch generator states and
  counters, *together with* the agent's weights and architecture, so that this one file restores a
  run on its own.

How a save survives an interruption (Ctrl-C, a crash, a full disk) at any moment:

- every file is written to a temporary sibling and moved over its name when complete
  (:mod:`cso_tutorial.files`), so no file is ever half written;
- ``train_state.pt`` is self-contained, so resuming reads one file, replaced in one step: the old
  state or the new one, never a mix of two updates;
- ``config.json`` is written last and records the SHA-256 of ``agent.pt`` (``agent_sha256``); a
  save interrupted between the two leaves a pair that does not match, which :func:`load_agent`
  refuses instead of pairing new weights with an old config. (Checkpoints written before this
  field existed, such as the shipped one, load without the check.)

Everything is read back with ``torch.load(..., weights_only=True)``: no pickled code runs. A
missing file raises FileNotFoundError; a corrupt file, an unknown format, weights that do not fit
the config or hold NaN/inf, or a mismatched pair raise ValueError naming the file.

**Limits** (:mod:`cso_tutorial.limits`): ``config.json`` is read only up to
:data:`MAX_CONFIG_BYTES` (1 MiB) and nested at most :data:`MAX_CONFIG_DEPTH` (32) levels; a
torch file (``agent.pt``, ``train_state.pt``) up to :data:`MAX_TORCH_BYTES` (256 MiB, its zip's
members unpacked included), in ``torch.save``'s zip format. The shipped checkpoints' largest
``agent.pt`` is 8.3 MB and their ``config.json`` 5 kB.
"""

from __future__ import annotations

import hashlib
import io
import json
import warnings
from collections.abc import Iterable
from pathlib import Path

import torch

from ..files import atomic_write_bytes, atomic_write_text
from ..limits import MiB, load_torch, parse_json, read_bytes
from .agents import CsoAgent, CsoAgentConfig

FORMAT = 1
CONFIG_FILE, AGENT_FILE, TRAIN_STATE_FILE = "config.json", "agent.pt", "train_state.pt"
#: Keys :func:`save_checkpoint` adds to ``train_state.pt`` (the agent's weights and architecture).
AGENT_STATE_KEY, AGENT_CONFIG_KEY = "agent", "agent_config"
#: Limits on what is read (see the module docstring).
MAX_CONFIG_BYTES = 1 * MiB
MAX_CONFIG_DEPTH = 32
MAX_TORCH_BYTES = 256 * MiB


def save_torch(path: Path, obj) -> str:
    """``torch.save`` ``obj`` to ``path`` atomically; return the SHA-256 of the bytes written."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    data = buffer.getvalue()
    atomic_write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def save_checkpoint(
    folder: str | Path,
    agent: CsoAgent,
    extra: dict | None = None,
    train_state: dict | None = None,
) -> Path:
    """Write ``agent`` (and optionally the training state) to ``folder``.

    Order: ``agent.pt``, then ``train_state.pt``, then ``config.json`` (with ``agent.pt``'s hash),
    each file atomically (see the module docstring).

    Args:
        folder: target folder (created).
        agent: the agent to save.
        extra: JSON-serialisable entries added to ``config.json`` (training config, command, ...).
        train_state: tensors/dicts for resuming (e.g. ``{"optimizer": opt.state_dict()}``); its
            keys must not be ``"agent"`` or ``"agent_config"``, which this function adds.

    Returns:
        The folder.
    """
    folder = Path(folder)
    if train_state is not None and {AGENT_STATE_KEY, AGENT_CONFIG_KEY} & set(train_state):
        raise ValueError(
            f"save_checkpoint: train_state keys {AGENT_STATE_KEY!r} and {AGENT_CONFIG_KEY!r} are "
            "reserved (the agent's weights and architecture are added here)"
        )
    folder.mkdir(parents=True, exist_ok=True)
    weights = agent.state_dict()
    digest = save_torch(folder / AGENT_FILE, weights)
    if train_state is not None:
        full = {
            **train_state,
            AGENT_STATE_KEY: weights,
            AGENT_CONFIG_KEY: agent.config.to_dict(),
        }
        save_torch(folder / TRAIN_STATE_FILE, full)
    config = {
        "format": FORMAT,
        "agent": agent.config.to_dict(),
        **(extra or {}),
        "agent_sha256": digest,
    }
    atomic_write_text(folder / CONFIG_FILE, json.dumps(config, indent=2) + "\n")
    return folder


def read_config(folder: str | Path) -> dict:
    """The parsed ``config.json`` of a checkpoint folder (format checked)."""
    path = Path(folder) / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint config not found: {path}")
    hint = "cso_tutorial.cso.checkpoint.MAX_CONFIG_BYTES sets it"
    raw = read_bytes(path, MAX_CONFIG_BYTES, "the checkpoint config", hint)
    config = parse_json(raw, str(path), MAX_CONFIG_DEPTH)
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        got = config.get("format") if isinstance(config, dict) else type(config).__name__
        raise ValueError(f"{path}: field 'format' must be {FORMAT}, got {got!r}")
    return config


def torch_load(
    path: Path, limit: int | None = None, hint: str = "cso_tutorial.cso.checkpoint.MAX_TORCH_BYTES"
) -> tuple[object, str]:
    """``torch.load(..., weights_only=True)`` of ``path`` and the SHA-256 of the bytes read.

    ``limit`` (default :data:`MAX_TORCH_BYTES`) bounds the file and its members unpacked;
    ``hint`` names the constant that sets it, for the message.
    """
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint file not found: {path}")
    limit = MAX_TORCH_BYTES if limit is None else limit
    data = read_bytes(path, limit, "the torch file", f"{hint} sets it")
    obj = load_torch(data, str(path), limit, f"{hint} sets it")
    return obj, hashlib.sha256(data).hexdigest()


def check_finite(obj, path: str | Path, name: str = "") -> None:
    """Raise ValueError naming ``path`` and the tensor if a float tensor in ``obj`` (a tensor or
    nested dicts/lists of them; other entries are skipped) holds NaN or inf."""
    if isinstance(obj, torch.Tensor):
        if obj.is_floating_point() and not bool(torch.isfinite(obj).all()):
            bad = int((~torch.isfinite(obj)).sum())
            kinds = [k for k, f in (("NaN", torch.isnan), ("inf", torch.isinf)) if f(obj).any()]
            raise ValueError(
                f"{path}: tensor {name or '<root>'!r} holds {bad} non-finite value(s) "
                f"({' and '.join(kinds)}) of {obj.numel()}; refusing weights that would make "
                "the outputs NaN (did the run diverge?)"
            )
    elif isinstance(obj, dict):
        for key, value in obj.items():
            check_finite(value, path, f"{name}.{key}" if name else str(key))
    elif isinstance(obj, list | tuple):
        for k, value in enumerate(obj):
            check_finite(value, path, f"{name}[{k}]")


def _agent_from_state(config_dict, state, state_path: Path, config_path: Path) -> CsoAgent:
    """A :class:`CsoAgent` of architecture ``config_dict`` with the weights ``state`` (checked)."""
    try:
        agent = CsoAgent(CsoAgentConfig.from_dict(config_dict))
    except (ValueError, TypeError, AttributeError) as err:
        raise ValueError(f"{config_path}: field 'agent' is not an agent config: {err}") from err
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        got = type(state).__name__
        raise ValueError(f"{state_path}: expected a state dict of tensors, got {got}")
    check_finite(state, state_path)
    try:
        agent.load_state_dict(state)
    except RuntimeError as err:
        first = str(err).splitlines()
        detail = " ".join(line.strip() for line in first[:3])
        raise ValueError(
            f"{state_path}: weights do not match the architecture in {config_path}: {detail}"
        ) from err
    return agent


def load_agent(folder: str | Path) -> tuple[CsoAgent, dict]:
    """Rebuild the agent of a checkpoint folder.

    Returns:
        ``(agent, config)``: the agent in eval mode and the parsed ``config.json``.

    Raises:
        FileNotFoundError: ``config.json`` or ``agent.pt`` is missing.
        ValueError: a file is corrupt, ``agent.pt`` is not the file ``config.json`` was written
            with (an interrupted save), or the weights do not match the config's architecture or
            hold NaN/inf.
    """
    folder = Path(folder)
    config = read_config(folder)
    path = folder / AGENT_FILE
    state, digest = torch_load(path)
    expected = config.get("agent_sha256")
    if expected is not None and digest != expected:
        raise ValueError(
            f"{path} is not the file {folder / CONFIG_FILE} was saved with (its SHA-256 differs "
            "from field 'agent_sha256'): a save was interrupted between the two files, or "
            "agent.pt was changed since; resume the run, which rewrites both, or use another "
            "checkpoint"
        )
    agent = _agent_from_state(config.get("agent"), state, path, folder / CONFIG_FILE)
    agent.eval()
    return agent, config


def load_train_state(folder: str | Path, required: Iterable[str] = ()) -> tuple[CsoAgent, dict]:
    """The agent and the training state of a checkpoint folder's ``train_state.pt`` (for
    ``--resume``), all from that one file.

    Args:
        folder: The checkpoint folder.
        required: Keys the state must hold (those the caller's ``train_state`` had when saved).

    Returns:
        ``(agent, state)``: the agent in eval mode and the dict passed to :func:`save_checkpoint`
        as ``train_state``. A ``train_state.pt`` written before the weights lived in it (no
        ``"agent"`` key) falls back to the folder's ``agent.pt``, with a warning.

    Raises:
        FileNotFoundError: ``train_state.pt`` is missing.
        ValueError: it is corrupt, not a dict, lacks a ``required`` key (all missing ones are
            named), or holds weights that do not fit or hold NaN/inf.
    """
    folder = Path(folder)
    path = folder / TRAIN_STATE_FILE
    state, _ = torch_load(path)
    if not isinstance(state, dict):
        raise ValueError(f"{path}: expected a dict, got {type(state).__name__}")
    required = tuple(required)
    missing = [key for key in required if key not in state]
    if missing:
        raise ValueError(
            f"{path}: missing required key(s) {', '.join(map(repr, missing))}; a resumable "
            f"training state holds {', '.join(map(repr, required))} (the file is damaged or "
            "was not written by this training)"
        )
    state = dict(state)
    if AGENT_STATE_KEY not in state:
        warnings.warn(
            f"{path} was written by an older version without the weights in it; taking them from "
            f"{folder / AGENT_FILE}, which an interrupted save may have left one update apart",
            stacklevel=2,
        )
        agent, _ = load_agent(folder)
    else:
        agent = _agent_from_state(
            state.pop(AGENT_CONFIG_KEY, None), state.pop(AGENT_STATE_KEY), path, path
        )
        agent.eval()
    check_finite(state, path)
    return agent, state
