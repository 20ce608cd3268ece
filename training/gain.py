"""Post-hoc output gain: per channel, the least-squares slope of held-out truth on the prediction's deviation.

A network trained under dropout and input noise answers held-out audio with a timid face: its output
moves at a fraction of the truth's spread, by less than its correlation with the truth warrants. The
slope g = cov(truth - m, pred - m) / var(pred - m) around the training mean pose m is the gain that
minimises held-out squared error (std ratio becomes about r); fitted on takes the network did not train
on, it is no peek at a test take.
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


def apply_gains(pred: np.ndarray, mean: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """The prediction's deviation from the mean pose scaled per channel."""
    return mean + gains * (pred - mean)
