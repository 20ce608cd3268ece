"""Training losses: masked Huber on the targets, a smoothness term between adjacent predicted frames, a velocity
term on their frame-to-frame changes and a spread term on each channel's standard deviation."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def masked_huber(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor, delta: float = 1.0) -> torch.Tensor:
    """Huber loss (delta 1, values on the 0-1 scale) averaged over recorded channels only."""
    per = F.huber_loss(pred, target, reduction="none", delta=delta)
    m = mask.to(per.dtype)
    return (per * m).sum() / m.sum().clamp_min(1.0)


def smoothness(pred: torch.Tensor, mask: torch.Tensor | None = None, eps: float = 1e-8) -> torch.Tensor:
    """Mean cosine distance 1 - cos(y_t, y_t+1) between adjacent predicted frames of each run.

    `pred` is (runs, frames, channels). The paper writes "cosine similarity" for this term, but a
    similarity rewards change; the distance, which is what smooths, is what is minimised here.
    Unrecorded channels (mask false) are left out of the vectors.
    """
    a, b = pred[:, :-1], pred[:, 1:]
    if mask is not None:
        m = (mask[:, :-1] & mask[:, 1:]).to(pred.dtype)
        a, b = a * m, b * m
    cos = F.cosine_similarity(a, b, dim=-1, eps=eps)
    return (1.0 - cos).mean()


VELOCITY_DELTA = 0.1  # Huber's delta for frame-to-frame changes (0-1 scale): quadratic up to a tenth of the range


def velocity(pred: torch.Tensor, target: torch.Tensor, frame_mask: torch.Tensor) -> torch.Tensor:
    """Huber (delta 0.1) between predicted and true changes from each frame to the next, over pairs both recorded.

    Not in the paper: an addition measured on FACEGOOD's folds of takes (docs/benchmarks.md, "Does the face move?"); weight 0 is
    the paper's loss. `pred` and `target` are (runs, frames, channels); `frame_mask` is recorded and valid.
    """
    both = (frame_mask[:, 1:] & frame_mask[:, :-1]).to(pred.dtype)
    per = F.huber_loss(pred[:, 1:] - pred[:, :-1], target[:, 1:] - target[:, :-1], reduction="none", delta=VELOCITY_DELTA)
    return (per * both).sum() / both.sum().clamp_min(1.0)


def spread(pred: torch.Tensor, target: torch.Tensor, frame_mask: torch.Tensor) -> torch.Tensor:
    """Mean over channels of |std(prediction) - std(truth)| across the batch's recorded, valid frames.

    Not in the paper: it makes the face move as much as the actor's at a cost in RMSE, measured on FACEGOOD's folds
    (docs/benchmarks.md, "Does the face move?"); weight 0 leaves it out. Channels with fewer than two frames in the batch are
    left out.
    """
    m = frame_mask.to(pred.dtype)
    n = m.sum(dim=(0, 1))
    used = n > 1
    n = n.clamp_min(1.0)

    def std(x: torch.Tensor) -> torch.Tensor:
        mean = (x * m).sum(dim=(0, 1)) / n
        return (((x - mean) ** 2 * m).sum(dim=(0, 1)) / n + 1e-8).sqrt()

    gap = (std(pred) - std(target)).abs() * used.to(pred.dtype)
    return gap.sum() / used.sum().clamp_min(1)


def total_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor, valid: torch.Tensor,
               w2: float, w_vel: float = 0.0, w_spread: float = 0.0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Huber on valid frames plus w2 x smoothness, w_vel x velocity and w_spread x spread, for (runs, frames,
    channels) tensors; returns (total, target, smooth)."""
    frame_mask = mask & valid[..., None]
    target_term = masked_huber(pred, target, frame_mask)
    smooth_term = smoothness(pred, mask) if pred.shape[1] > 1 else pred.new_zeros(())
    total = target_term + w2 * smooth_term
    if w_vel and pred.shape[1] > 1:
        total = total + w_vel * velocity(pred, target, frame_mask)
    if w_spread:
        total = total + w_spread * spread(pred, target, frame_mask)
    return total, target_term, smooth_term
