"""An ensemble of networks trained alike from different seeds: their outputs averaged, one module for inference and export."""

from __future__ import annotations

import torch
from torch import nn


class Ensemble(nn.Module):
    """The mean of its members' outputs."""

    def __init__(self, members: list[nn.Module]) -> None:
        super().__init__()
        self.members = nn.ModuleList(members)

    @property
    def fixed(self) -> torch.Tensor:
        """Channels every member outputs as the training mean."""
        return self.members[0].fixed

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(batch, window, features) to the members' mean (batch, channels)."""
        return torch.stack([m(x) for m in self.members]).mean(dim=0)
