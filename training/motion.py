"""Does the face move? Per-channel motion statistics of predictions against truth (Pearson r, std and p99 ratios)."""

from __future__ import annotations

import numpy as np

from dataset.shards.loader import TakeArrays

STATS = ("r", "std_ratio", "p99_ratio")
TINY = 1e-12  # a std at or below this is a constant signal


def frames(preds: list[np.ndarray], takes: list[TakeArrays], j: int) -> tuple[np.ndarray, np.ndarray]:
    """Prediction and truth (both 0-1) of channel `j` over the valid frames of the takes where it is recorded."""
    ps, ys = [np.empty(0)], [np.empty(0)]
    for p, t in zip(preds, takes):
        m = t.valid & t.mask[:, j]
        ps.append(np.asarray(p[m, j], np.float64))
        ys.append(np.asarray(t.targets[m, j] / 100.0, np.float64))  # scaled as trainer.rmse scales it
    return np.concatenate(ps), np.concatenate(ys)


def stats(pred: np.ndarray, truth: np.ndarray) -> dict[str, float | None]:
    """Pearson r, std ratio and p99 ratio (prediction over truth) of two series; None where undefined, never NaN.

    A constant prediction has r 0.0 and std ratio 0.0; a constant truth r 0.0 and no std ratio; a truth whose 99th
    percentile is 0 no p99 ratio; no frames at all, none of the three.
    """
    if len(pred) == 0:
        return {k: None for k in STATS}
    sp, sy = float(pred.std()), float(truth.std())
    if sp <= TINY or sy <= TINY:
        r = 0.0
    else:
        r = float(np.clip(np.mean((pred - pred.mean()) * (truth - truth.mean())) / (sp * sy), -1.0, 1.0))
    q_truth = float(np.percentile(truth, 99))
    return {"r": r,
            "std_ratio": None if sy <= TINY else (0.0 if sp <= TINY else sp / sy),
            "p99_ratio": None if q_truth == 0 else float(np.percentile(pred, 99)) / q_truth}


def channel_stats(preds: list[np.ndarray], takes: list[TakeArrays], channel_index: int) -> dict[str, float | None]:
    """Motion statistics of one channel over the valid frames of the takes where it is recorded."""
    return stats(*frames(preds, takes, channel_index))


def truth_std(takes: list[TakeArrays], channel_index: int) -> float:
    """Std (0-1 scale) of a channel's truth over the valid frames of the takes where it is recorded; 0.0 with none."""
    y = [np.asarray(t.targets[t.valid & t.mask[:, channel_index], channel_index] / 100.0, np.float64) for t in takes]
    y = np.concatenate([np.empty(0), *y])
    return float(y.std()) if len(y) else 0.0


def medians(per_channel: dict[str, dict], channels: list[str]) -> dict[str, float | int | None]:
    """Median of each statistic over the named channels (None values left out; None when no value), and their count."""
    out: dict[str, float | int | None] = {}
    for k in STATS:
        vals = [per_channel[c][k] for c in channels if per_channel[c].get(k) is not None]
        out[k] = float(np.median(vals)) if vals else None
    out["channels"] = len(channels)
    return out


def summary(per_channel: dict[str, dict], stds: dict[str, float], threshold: float,
            mouth: set | None = None) -> dict[str, float | int | None]:
    """Medians over the mouth channels whose truth std is above `threshold` (`mouth` None: every channel is), else
    over all channels above it, else over all of them."""
    moving = [c for c in per_channel if stds.get(c, 0.0) > threshold]
    chosen = [c for c in moving if mouth is None or c in mouth] or moving or list(per_channel)
    return medians(per_channel, chosen)


def rounded(values: dict, digits: int = 4) -> dict:
    """The dict with its float values rounded (None and ints kept)."""
    return {k: round(v, digits) if isinstance(v, float) else v for k, v in values.items()}
