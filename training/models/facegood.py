"""A FACEGOOD-style baseline: LPC windows through a formant and an articulation convolution stack.

Written from FACEGOOD's Audio2Face (github.com/FACEGOOD/FACEGOOD-Audio2Face, MIT; `code/train/model_paper.py` and
`model_torch.py`), which follows Karras et al. 2017 ("Audio-driven facial animation by joint end-to-end learning of
pose and emotion", SIGGRAPH). Its input per video frame is 64 audio frames x 32 LPC coefficients; a "formant
analysis" stack of 5 convolutions along the LPC axis (kernel 3, stride 2, "same" padding; channels 72, 108, 162,
243, 256; the last kernel 2) folds 32 coefficients to 1; an "articulation" stack of 5 convolutions along time
(kernel 3, stride 2, 256 channels; the last kernel 4, stride 4) folds 64 frames to 1; all ReLU; then a dense layer
of 150 units (linear, as theirs), dropout, and a dense layer to the rig's channels.

Deviations: FACEGOOD's emotion input (16 learnt channels concatenated at every articulation layer, with its
regulariser loss_R) is left out, as is its loss (position + motion between paired frames): this net trains with
the project's loss (training/losses.py) like the other kinds, so that the kinds differ in their network and input
only. Its LPC input comes from dataset/features/lpc.py (44.1 kHz, 533 ms windows; see the deviations there). Weights start
with PyTorch's default initialisation (FACEGOOD: TensorFlow's defaults). Outputs pass OutputPrior.finish, as the
other networks'.
"""

from __future__ import annotations

import torch
from torch import nn

from dataset.features.lpc import ORDER, SUBFRAMES

from .prior import OutputPrior

FORMANT = (72, 108, 162, 243, 256)  # FACEGOOD's channels along the LPC axis
ARTICULATION = 256
DENSE = 150


class FacegoodNet(OutputPrior):
    """(batch, 16, 128) LPC windows (16 video frames x 4 sub-frames x 32 coefficients) to (batch, channels)."""

    def __init__(self, n_features: int = SUBFRAMES * ORDER, n_out: int = 51, dense: int = DENSE,
                 dropout: float = 0.0) -> None:
        super().__init__()
        if n_features != SUBFRAMES * ORDER:
            raise ValueError(f"facegood: {n_features} input features per frame, expected {SUBFRAMES} sub-frames x {ORDER} "
                             "LPC coefficients (the shards' lpc column)")
        self.per_frame = n_features // ORDER  # sub-frames per video frame
        layers, c = [], 1
        for i, width in enumerate(FORMANT):  # along the LPC axis (height): 32 -> 16 -> 8 -> 4 -> 2 -> 1
            last = i == len(FORMANT) - 1
            layers += [nn.Conv2d(c, width, (2, 1) if last else (3, 1), stride=(2, 1), padding=(0, 0) if last else (1, 0)),
                       nn.ReLU()]
            c = width
        for i in range(5):  # along time (width): 64 -> 32 -> 16 -> 8 -> 4 -> 1
            last = i == 4
            layers += [nn.Conv2d(c, ARTICULATION, (1, 4) if last else (1, 3), stride=(1, 4) if last else (1, 2),
                                 padding=(0, 0) if last else (0, 1)), nn.ReLU()]
            c = ARTICULATION
        self.convs = nn.Sequential(*layers)
        self.dense = nn.Linear(ARTICULATION, dense)
        self.drop = nn.Dropout(dropout)
        self.out = nn.Linear(dense, n_out)
        self.init_prior(n_out)

    def output_layer(self) -> nn.Linear:
        """The last dense layer."""
        return self.out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(batch, frames, sub-frames x 32) windows to (batch, channels) on the 0-1 scale."""
        b = x.shape[0]
        lpc = x.reshape(b, -1, ORDER).transpose(1, 2).unsqueeze(1)  # (B, 1, 32 coefficients, 64 sub-frames)
        h = self.convs(lpc)  # (B, 256, 1, 1) for a 64-sub-frame window
        return self.finish(self.out(self.drop(self.dense(h.flatten(1)))))
