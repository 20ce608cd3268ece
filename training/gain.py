"""Post-hoc output gains: a fixed per-channel slope fitted on validation takes, and the per-take spread restoration.

A network trained under dropout and input noise answers held-out audio with a timid face: its output
moves at a fraction of the truth's spread, by less than its correlation with the truth warrants. The
slope g = cov(truth - m, pred - m) / var(pred - m) around the training mean pose m is the gain that
minimises held-out squared error (std ratio becomes about r); fitted on takes the network did not train
on, it is no peek at a test take.

A fixed gain fitted on some takes does not carry to others (on FACEGOOD's folds it loses RMSE, bench/motion.py):
how timid the output is varies from take to take. The spread restoration (`restore_spread`, the training
setting `motion`) instead scales each channel of a whole take's prediction around that prediction's own mean,
until its spread is `motion` times the training truth's spread on that channel (never shrinking, at most
MAX_GAIN). It reads nothing but the prediction and the training takes' statistics.
"""

from __future__ import annotations

import numpy as np

MAX_GAIN = 4.0  # a slope this large would amplify noise more than it restores motion


def fit_gains(preds: list[np.ndarray], truths: list[np.ndarray], masks: list[np.ndarray], mean: np.ndarray,
              max_gain: float = MAX_GAIN) -> np.ndarray:
    """Per-channel gains in [1, max_gain] from held-out (frames, channels) predictions and truths on the 0-1 scale.

    Channels with no held-out frames, or whose prediction does not move, keep gain 1; the gain never
    shrinks motion (below 1 the model would have been over-confident, which is not what we correct).
    """
    p = np.concatenate(preds).astype(np.float64) - mean
    t = np.concatenate(truths).astype(np.float64) - mean
    m = np.concatenate(masks).astype(bool)
    n = m.sum(axis=0)
    pp = np.where(m, p * p, 0.0).sum(axis=0)
    pt = np.where(m, p * t, 0.0).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where((n > 0) & (pp > 1e-12), pt / np.maximum(pp, 1e-300), 1.0)
    return np.clip(g, 1.0, max_gain).astype(np.float32)


def spread(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per-channel population std of (frames, channels) values over the frames `mask` (frames, channels) holds."""
    m = mask.astype(bool)
    n = np.maximum(m.sum(axis=0), 1)
    x = values.astype(np.float64)
    mu = np.where(m, x, 0.0).sum(axis=0) / n
    return np.sqrt(np.where(m, (x - mu) ** 2, 0.0).sum(axis=0) / n)


def restore_spread(pred: np.ndarray, truth_std: np.ndarray, target: float, frames: np.ndarray | None = None,
                   max_gain: float = MAX_GAIN) -> np.ndarray:
    """A whole take's (frames, channels) prediction on the 0-1 scale with each channel's motion around its own mean
    scaled to `target` times `truth_std` (gain in [1, max_gain]; channels that do not move keep gain 1), clipped to
    0-1; `frames` (a boolean row mask) are the rows its statistics are taken over (default: all)."""
    rows = pred if frames is None else pred[np.asarray(frames, bool)]
    if target <= 0 or len(rows) < 2:
        return pred
    rows = rows.astype(np.float64)
    mu, sd = rows.mean(axis=0), rows.std(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where((sd > 1e-6) & (truth_std > 0), target * truth_std / np.maximum(sd, 1e-12), 1.0)
    g = np.clip(g, 1.0, max_gain)
    return np.clip(mu + g * (pred.astype(np.float64) - mu), 0.0, 1.0).astype(pred.dtype)


def apply_gains(pred: np.ndarray, mean: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """The prediction's deviation from the mean pose scaled per channel."""
    return mean + gains * (pred - mean)
