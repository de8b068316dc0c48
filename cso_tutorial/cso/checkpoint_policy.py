"""The global policy of a learned model loaded from its checkpoint folder
(:class:`CheckpointPolicy`): what CSO's, ANS's, NeuralCoMapping's and ARiADNE's policies share."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ..exploration.policies import GlobalPolicy
from .checks import check_bool, check_seed


class CheckpointPolicy(GlobalPolicy):
    """A learned global policy, loaded from its checkpoint folder: the part that CSO's, ANS's,
    NeuralCoMapping's and ARiADNE's policies share.

    A subclass sets :attr:`label` and :attr:`train_hint` (for the message of a missing
    checkpoint) and defines :meth:`default_folder`, :meth:`load` and ``reset``/``select``.

    Args:
        checkpoint: The checkpoint folder (default :meth:`default_folder`).
        deterministic: Act on the most probable choice (True) or sample.
        seed: Seeds the sampling when ``deterministic`` is False.

    Raises:
        FileNotFoundError: the folder has no ``config.json`` (the message names the command that
            trains one).
        ValueError: a bad argument, or a checkpoint of another kind (:meth:`load`).
    """

    #: The policy's name in messages ("ANS").
    label = ""
    #: How to make the default checkpoint (named when it is missing).
    train_hint = ""

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        deterministic: bool = True,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        self.deterministic = check_bool("deterministic", deterministic)
        self.seed = check_seed(seed)
        if checkpoint is not None and not isinstance(checkpoint, str | Path):
            raise ValueError(f"checkpoint must be a folder path or None, got {checkpoint!r}")
        folder = Path(checkpoint) if checkpoint is not None else self.default_folder()
        if not (folder / "config.json").is_file():
            raise FileNotFoundError(
                f"no {self.label} checkpoint in {folder} (config.json missing); {self.train_hint}"
            )
        torch.set_num_threads(1)  # one decision is a small network: threads only add overhead
        self.agent, self.config = self.load(folder)
        self.checkpoint = folder
        self.reset()

    def default_folder(self) -> Path:
        """The shipped checkpoint folder of this policy."""
        raise NotImplementedError

    def load(self, folder: Path) -> tuple[nn.Module, dict]:
        """``(agent, stored config)`` of the checkpoint in ``folder``."""
        raise NotImplementedError
