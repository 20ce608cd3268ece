"""Cross-validation by take of one network's settings: train on the other folds, score the held-out fold."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

from dataset.shards.loader import TakeArrays

from .folds import without
from .trainer import TrainConfig, mean_pose, rmse, train

EpochHook = Callable[[int, int, float], None]  # (fold index, epoch, held-out RMSE / mean-pose RMSE)


def mean_pose_rmse(train_takes: list[TakeArrays], held: list[TakeArrays]) -> float:
    """RMSE on `held` of the training takes' mean pose (the figure every gain is measured against)."""
    mean = mean_pose(train_takes)
    return rmse([np.tile(mean, (len(t.valid), 1)) for t in held], held)


def fold_score(cfg: TrainConfig, train_takes: list[TakeArrays], held: list[TakeArrays], work: Path,
               on_epoch: Callable[[int, float], None] | None = None) -> dict:
    """Train for cfg.epochs (no early stopping: the held-out fold chooses nothing) and score the last epoch."""
    base = mean_pose_rmse(train_takes, held)

    def progress(event: dict) -> None:
        if event.get("epoch_end") and on_epoch is not None:
            on_epoch(int(event["epoch"]), float(event["val_rmse"]) / base)

    summary = train(cfg, train_takes, held, work, progress=progress, log=lambda _msg: None, keep_last=True)
    final = float(summary["best_val"])
    return {"rmse": round(final, 6), "mean_pose_rmse": round(base, 6), "ratio": round(final / base, 6),
            "epochs": int(summary["epochs"]), "frames": int(sum(t.valid.sum() for t in train_takes))}


def cross_validate(cfg: TrainConfig, takes: list[TakeArrays], folds: list[list[str]],
                   on_epoch: EpochHook | None = None, on_fold: Callable[[int, dict], None] | None = None) -> dict:
    """Scores of `cfg` over the folds: per fold, and their mean and spread of RMSE / mean-pose RMSE."""
    by_id = {t.take: t for t in takes}
    ids = [t.take for t in takes]
    scores = []
    for i, fold in enumerate(folds):
        held = [by_id[t] for t in fold]
        rest = [by_id[t] for t in without(ids, fold)]
        with tempfile.TemporaryDirectory(prefix="a2f-cv-") as tmp:
            hook = (lambda epoch, ratio, i=i: on_epoch(i, epoch, ratio)) if on_epoch else None
            score = {"fold": i, "held_out": fold, **fold_score(cfg, rest, held, Path(tmp), hook)}
        scores.append(score)
        if on_fold is not None:
            on_fold(i, score)
    return summarise(scores)


def summarise(scores: list[dict]) -> dict:
    """Mean and spread (population std) of the folds' ratios, as a gain below the mean pose."""
    ratios = [s["ratio"] for s in scores]
    mean = float(np.mean(ratios)) if ratios else math.nan
    return {"folds": scores, "ratio_mean": round(mean, 6), "ratio_std": round(float(np.std(ratios)), 6),
            "gain_mean": round(1.0 - mean, 6), "gain_min": round(1.0 - max(ratios), 6) if ratios else math.nan,
            "gain_max": round(1.0 - min(ratios), 6) if ratios else math.nan}
