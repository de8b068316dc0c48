"""The CSO critic: a CNN over the 6-channel exploration map (the CSO paper, section 3).

Input channels, in order: obstacle, frontiers, robot position, trajectory, explored, explorable.
A full ``(6, 480, 480)`` map is max-pooled by 4 to ``(6, 120, 120)``; the env's observation is
already pooled and passes straight through. Layer sizes follow NeuralCoMapping's
published critic:

    Conv(6->64, k6, s2) Conv(64->128, k6, s2) Conv(128->128, k5) Conv(128->64, k6, s2)
    Conv(64->16, k5), ReLU after each, flatten, Linear(15*15*16 -> 512 -> 256 -> 1)

NeuralCoMapping's flatten size 15 x 15 x 16 from a 120 x 120 input needs padding 2 on every
convolution (120 -> 60 -> 30 -> 30 -> 15 -> 15), which is what this module uses. ``widths``
scales the channel counts down for CPU training (documented in the checkpoint's config).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ..exploration.observation import MAP_CANVAS, MAP_CHANNELS, MAP_SIDE

#: Side of the full map and of the pooled map the convolutions see, cells.
FULL_SIDE, POOLED_SIDE = MAP_CANVAS, MAP_SIDE


@dataclass
class CriticConfig:
    """Sizes of the CNN critic (defaults: NeuralCoMapping's)."""

    in_channels: int = len(MAP_CHANNELS)
    """map channels (obstacle, frontiers, robot, trajectory, explored, explorable)"""
    widths: tuple[int, int, int, int, int] = (64, 128, 128, 64, 16)
    """output channels of the 5 convolutions"""
    hidden: tuple[int, int] = (512, 256)
    """widths of the first two linear layers (the third outputs the value)"""


class CnnCritic(nn.Module):
    """State value ``V(s)`` from the exploration map: ``(B, 6, 480|120, 480|120) -> (B,)``."""

    #: (kernel, stride) of the five convolutions; padding 2 throughout (see module docstring).
    KERNELS = ((6, 2), (6, 2), (5, 1), (6, 2), (5, 1))

    def __init__(self, config: CriticConfig | None = None) -> None:
        super().__init__()
        self.config = config or CriticConfig()
        c = self.config
        if len(c.widths) != len(self.KERNELS):
            raise ValueError(
                f"CriticConfig.widths needs {len(self.KERNELS)} entries, got {c.widths}"
            )
        layers: list[nn.Module] = []
        n_in = c.in_channels
        for n_out, (k, s) in zip(c.widths, self.KERNELS, strict=True):
            layers += [nn.Conv2d(n_in, n_out, k, stride=s, padding=2), nn.ReLU()]
            n_in = n_out
        self.conv = nn.Sequential(*layers, nn.Flatten())
        side = POOLED_SIDE
        for k, s in self.KERNELS:
            side = (side + 4 - k) // s + 1
        # oneDNN's convolutions run faster on channels-last tensors (NHWC): 1.4x for a
        # forward and backward pass of the training critic on one CPU thread; the same sums in
        # another order (values agree to ~1e-8).
        self.conv.to(memory_format=torch.channels_last)
        self.head = nn.Sequential(
            nn.Linear(side * side * n_in, c.hidden[0]),
            nn.ReLU(),
            nn.Linear(c.hidden[0], c.hidden[1]),
            nn.ReLU(),
            nn.Linear(c.hidden[1], 1),
        )

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        """Values ``(B,)`` of maps ``(B, C, 480, 480)`` (pooled here) or ``(B, C, 120, 120)``."""
        if maps.ndim == 3:
            maps = maps[None]
        c = self.config.in_channels
        if maps.ndim != 4 or maps.shape[1] != c or maps.shape[2] != maps.shape[3]:
            raise ValueError(f"critic input must be (B, {c}, S, S), got {tuple(maps.shape)}")
        if maps.shape[-1] == FULL_SIDE:
            maps = F.max_pool2d(maps, FULL_SIDE // POOLED_SIDE)
        elif maps.shape[-1] != POOLED_SIDE:
            raise ValueError(
                f"critic input side must be {FULL_SIDE} or {POOLED_SIDE}, got {maps.shape[-1]}"
            )
        maps = maps.contiguous(memory_format=torch.channels_last)
        return self.head(self.conv(maps)).squeeze(-1)
