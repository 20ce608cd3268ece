"""The ridge baseline: a linear map from a stacked window of standardised features to the rig's channels.

The regularisation is chosen by cross-validation by take over a grid (the same folds as the `tune`
stage), then the map is refitted on every training take. Closed form, so it costs seconds: the floor a
network must beat on any team's data.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

ALPHAS = (1.0, 10.0, 100.0, 1000.0, 10000.0)  # multiples of the window's dimension (scale-free on standardised input)


def stack(features: np.ndarray, context: int) -> np.ndarray:
    """Each frame's features with `context` frames either side (edges repeat the first and last frame)."""
    n = len(features)
    padded = np.concatenate([np.repeat(features[:1], context, 0), features, np.repeat(features[-1:], context, 0)])
    return np.concatenate([padded[i:i + n] for i in range(2 * context + 1)], axis=1)


def solve(x: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Weights and bias minimising |xW + b - y|^2 + alpha |W|^2 (x standardised, b unpenalised)."""
    xm, ym = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - xm, y - ym
    gram = xc.T @ xc + alpha * np.eye(x.shape[1])
    w = np.linalg.solve(gram, xc.T @ yc)
    return w, ym - xm @ w


@dataclass
class Ridge:
    """A fitted ridge map with its feature normalisation, context and chosen regularisation."""

    weights: np.ndarray
    bias: np.ndarray
    feat_mean: np.ndarray
    feat_std: np.ndarray
    context: int
    alpha: float

    def predict(self, features: np.ndarray) -> np.ndarray:
        """(frames, channels) on the 0-1 scale for one take's (frames, features)."""
        z = (features - self.feat_mean) / self.feat_std
        return (stack(z, self.context) @ self.weights + self.bias).astype(np.float32)

    def save(self, path: Path, channels: np.ndarray) -> None:
        """ridge.npz: arrays only (loaded with allow_pickle=False)."""
        np.savez(path, weights=self.weights.astype(np.float32), bias=self.bias.astype(np.float32),
                 feat_mean=self.feat_mean.astype(np.float32), feat_std=self.feat_std.astype(np.float32),
                 context=np.int64(self.context), alpha=np.float64(self.alpha), channels=channels)

    @classmethod
    def load(cls, path: Path) -> "Ridge":
        """A model saved by `save`."""
        with np.load(path, allow_pickle=False) as z:
            return cls(z["weights"], z["bias"], z["feat_mean"], z["feat_std"], int(z["context"]), float(z["alpha"]))


def fold_errors(xs: list[np.ndarray], ys: list[np.ndarray], folds: list[list[int]], alphas: tuple[float, ...]) -> np.ndarray:
    """Squared-error sums per (alpha, fold): fit on the other folds' takes, score the fold's."""
    out = np.zeros((len(alphas), len(folds)))
    for f, held in enumerate(folds):
        rest = [i for i in range(len(xs)) if i not in held]
        x, y = np.concatenate([xs[i] for i in rest]), np.concatenate([ys[i] for i in rest])
        xh, yh = np.concatenate([xs[i] for i in held]), np.concatenate([ys[i] for i in held])
        for a, alpha in enumerate(alphas):
            w, b = solve(x, y, alpha * x.shape[1])
            out[a, f] = float(((xh @ w + b - yh) ** 2).sum())
    return out


def fit(features: list[np.ndarray], targets: list[np.ndarray], valid: list[np.ndarray], folds: list[list[int]],
        context: int = 10, alphas: tuple[float, ...] = ALPHAS) -> tuple[Ridge, dict]:
    """Choose alpha by the folds of take indices (lowest held-out squared error over valid frames), refit on
    every take; returns the model and the CV table."""
    allf = np.concatenate(features).astype(np.float64)
    mean, std = allf.mean(axis=0), allf.std(axis=0) + 1e-6
    xs = [stack((f - mean) / std, context)[v] for f, v in zip(features, valid)]
    ys = [t[v].astype(np.float64) for t, v in zip(targets, valid)]
    errors = fold_errors(xs, ys, folds, alphas) if len(folds) >= 2 else np.zeros((len(alphas), 0))
    best = int(np.argmin(errors.sum(axis=1))) if errors.size else len(alphas) // 2
    x, y = np.concatenate(xs), np.concatenate(ys)
    w, b = solve(x, y, alphas[best] * x.shape[1])
    table = {"alphas": list(alphas), "held_out_sse": errors.sum(axis=1).round(6).tolist(), "alpha": alphas[best]}
    return Ridge(w, b, mean, std, context, alphas[best]), table
