"""The paper's attention BiLSTM and the LSTM baseline (Fan et al.'s stacked BiLSTM, no attention); `build` makes any
network kind (the FACEGOOD-style CNN lives in facegood.py)."""

from __future__ import annotations

import math

import torch
from torch import nn

from dataset.features.mfcc import window_reach

from .prior import OutputPrior


def gaussian_init(module: nn.Module, gain: float = 1.0) -> None:
    """Gaussian initialisation, as the paper says; std 1/sqrt(fan_in) so that activations keep their scale."""
    for name, p in module.named_parameters():
        if p.dim() >= 2:
            nn.init.normal_(p, 0.0, gain / math.sqrt(p.shape[1]))
        elif "bias" in name:
            nn.init.zeros_(p)
        else:
            nn.init.normal_(p, 0.0, gain / math.sqrt(p.shape[0]))


def frame_row(window: int, future: int | None = None) -> int:
    """The row of a window that is its own frame: the centre (window // 2), or `future` rows before the end."""
    return window_reach(window, future)[0]


class BiLSTMAttention(OutputPrior):
    """Two BiLSTM layers, attention over their outputs, two dense layers to the rig's channels (Tian et al. 2019).

    alpha = softmax(w^T tanh(H) + b) over the window's time steps and y = H alpha^T (the paper writes
    sigma for the non-linearity; tanh is the usual choice). The output network is linear: a basis layer,
    then the weighted sum of the basis vectors.

    Deviation: `b` is a learned bias per time step of the window (location-aware attention, as in the
    paper's own reference [15], Chorowski et al.), initialised as a Gaussian of `position_std` frames
    (4 by default) around the frame's row (the centre; `future` frames before the end when given). With content scores alone (b = 0) the attention has no way to find the window's centre in
    BiLSTM outputs that carry little position information, and on our data the model stayed at the mean
    pose; `position_bias=False` gives the paper's exact form.
    """

    def __init__(self, n_features: int = 39, hidden: int = 256, n_basis: int = 128, n_out: int = 51,
                 window: int = 64, position_bias: bool = True, dropout: float = 0.0, position_std: float = 4.0,
                 future: int | None = None) -> None:
        super().__init__()
        self.lstm = nn.LSTM(n_features, hidden, num_layers=2, batch_first=True, bidirectional=True, dropout=dropout)
        self.drop = nn.Dropout(dropout)
        self.attn = nn.Linear(2 * hidden, 1, bias=False)  # w
        self.basis = nn.Linear(2 * hidden, n_basis)
        self.out = nn.Linear(n_basis, n_out)
        gaussian_init(self)
        self.position = None
        if position_bias:  # start focused on the frame's row (a Gaussian of `position_std` frames)
            t = torch.arange(window, dtype=torch.float32) - frame_row(window, future)
            self.position = nn.Parameter(-0.5 * (t / position_std) ** 2)
        self.init_prior(n_out)

    def output_layer(self) -> nn.Linear:
        """The last dense layer."""
        return self.out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(batch, 64, features) windows to (batch, channels) on the 0-1 scale."""
        h, _ = self.lstm(x)  # (B, T, 2H)
        h = self.drop(h)
        scores = self.attn(torch.tanh(h)).squeeze(-1)
        if self.position is not None:
            scores = scores + self.position[: h.shape[1]]
        alpha = torch.softmax(scores, dim=1)  # (B, T)
        y = torch.bmm(alpha.unsqueeze(1), h).squeeze(1)  # H alpha^T: (B, 2H)
        return self.finish(self.out(self.basis(self.drop(y))))


class StackedBiLSTM(OutputPrior):
    """The LSTM baseline: the same windows through stacked BiLSTMs, regressing the frame's row's output (the centre's,
    or `future` rows before the end)."""

    def __init__(self, n_features: int = 39, hidden: int = 256, n_out: int = 51, layers: int = 2,
                 dropout: float = 0.0, future: int | None = None) -> None:
        super().__init__()
        self.future = future
        self.lstm = nn.LSTM(n_features, hidden, num_layers=layers, batch_first=True, bidirectional=True, dropout=dropout)
        self.drop = nn.Dropout(dropout)
        self.head = nn.Linear(2 * hidden, n_out)
        gaussian_init(self)
        self.init_prior(n_out)

    def output_layer(self) -> nn.Linear:
        """The last dense layer."""
        return self.head

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(batch, 64, features) to (batch, channels)."""
        h, _ = self.lstm(x)
        return self.finish(self.head(self.drop(h[:, frame_row(x.shape[1], self.future)])))


def build(kind: str, n_features: int, hidden: int, n_out: int = 51, dropout: float = 0.0, window: int = 64,
          position_std: float = 4.0, members: int = 1, future: int | None = None) -> nn.Module:
    """A network by model kind, 'bilstm_attn', 'lstm' or 'facegood' (`hidden`: its dense width), with `n_out` outputs
    (the rig's channels), reading windows with `future` frames after their frame (None: centred); an Ensemble of
    `members`."""
    if members > 1:
        from .ensemble import Ensemble

        return Ensemble([build(kind, n_features, hidden, n_out, dropout, window, position_std, future=future)
                         for _ in range(members)])
    if kind == "bilstm_attn":
        return BiLSTMAttention(n_features, hidden, n_basis=max(32, hidden // 2), n_out=n_out, window=window, dropout=dropout,
                               position_std=position_std, future=future)
    if kind == "lstm":
        return StackedBiLSTM(n_features, hidden, n_out=n_out, dropout=dropout, future=future)
    if kind == "facegood":
        from .facegood import FacegoodNet

        return FacegoodNet(n_features, n_out=n_out, dense=hidden, dropout=dropout)
    raise ValueError(f"unknown network kind {kind!r}")


def start_from(net: nn.Module, weights: dict[str, torch.Tensor]) -> list[str]:
    """Copy `weights` into the network's parameters (not buffers) of the same name and shape, all but its output
    layer's (a start from a network pretrained on another rig); the names of those left as they were."""
    skip = {id(p) for p in net.output_layer().parameters()}
    left = []
    with torch.no_grad():
        for name, param in net.named_parameters():
            given = weights.get(name)
            if id(param) in skip or given is None or tuple(given.shape) != tuple(param.shape):
                left.append(name)
                continue
            param.copy_(given)
    return left
