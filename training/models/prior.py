"""The output stage every network kind shares: fixed channels at the training mean, and the output gain."""

from __future__ import annotations

import torch
from torch import nn


class OutputPrior(nn.Module):
    """Channels that never move in the training data are not learnt: they output the training mean.

    `fixed` and `fixed_value` are buffers, so checkpoints, inference and ONNX export carry them.
    """

    def init_prior(self, n_out: int) -> None:
        """Register the buffers (nothing fixed, gain 1)."""
        self.register_buffer("fixed", torch.zeros(n_out, dtype=torch.bool))
        self.register_buffer("fixed_value", torch.zeros(n_out))
        self.register_buffer("output_gain", torch.ones(n_out))  # post-hoc, around the mean pose (training/gain.py)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        """Checkpoints written before the output gain existed load with gain 1."""
        state_dict.setdefault(prefix + "output_gain", torch.ones_like(self.output_gain))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def set_prior(self, mean: torch.Tensor, fixed: torch.Tensor, bias_to_mean: bool) -> None:
        """Fix channels `fixed` at `mean`; optionally start the output layer's bias at the mean pose."""
        with torch.no_grad():
            self.fixed.copy_(fixed)
            self.fixed_value.copy_(mean)
            if bias_to_mean:
                self.output_layer().bias.copy_(mean)

    def finish(self, y: torch.Tensor) -> torch.Tensor:
        """The network's output with the fixed channels set and the others' motion scaled by the output gain."""
        return torch.where(self.fixed, self.fixed_value, self.fixed_value + self.output_gain * (y - self.fixed_value))
