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
               on_epoch: Callable[[int, float], None] | None = None,
               keep: dict[str, np.ndarray] | None = None, features: dict | None = None, start: Path | None = None) -> dict:
    """Train for cfg.epochs (no early stopping: the held-out fold chooses nothing) and score the last epoch.

    With `keep`, the last epoch's predictions of the held-out takes go into it by take id. `features` (the shards'
    feature params) tells tempo copies which columns are deltas; `start`: the pretrained checkpoint it starts from."""
    base = mean_pose_rmse(train_takes, held)

    def progress(event: dict) -> None:
        if event.get("epoch_end") and on_epoch is not None:
            on_epoch(int(event["epoch"]), float(event["val_rmse"]) / base)

    summary = train(cfg, train_takes, held, work, progress=progress, log=lambda _msg: None, keep_last=True,
                    meta={"features": features} if features is not None else None, start=start)
    final = float(summary["best_val"])
    if keep is not None or cfg.motion > 0:  # the score is of what ships: after the spread restoration when it is on
        preds = held_predictions(cfg, held, work / "best.pt")
        final = rmse(preds, held) if cfg.motion > 0 else final
        if keep is not None:
            keep.update(zip((t.take for t in held), preds))
    return {"rmse": round(final, 6), "mean_pose_rmse": round(base, 6), "ratio": round(final / base, 6),
            "epochs": int(summary["epochs"]), "frames": int(sum(t.valid.sum() for t in train_takes))}


def held_predictions(cfg: TrainConfig, held: list[TakeArrays], checkpoint: Path) -> list[np.ndarray]:
    """(frames, channels) predictions on the 0-1 scale of a fold's network on its held-out takes (each take's after
    the spread restoration when cfg.motion is on)."""
    from . import checkpoint as ckpt
    from .inputs import inputs
    from .trainer import kind_window, network, predict_takes

    cfg = kind_window(cfg)
    held = inputs(held, cfg.model)
    saved = ckpt.load(checkpoint)
    net = network(cfg, held[0].features.shape[1], held[0].targets.shape[1])
    net.load_state_dict(saved["model"])
    preds = predict_takes(net, held, saved["feat_mean"], saved["feat_std"], window=cfg.window, future=cfg.window_future)
    if cfg.motion <= 0:
        return preds
    from .gain import restore_spread

    spread = saved["truth_std"].numpy().astype(np.float64)
    return [restore_spread(np.clip(p, 0, 1), spread, cfg.motion) for p in preds]  # every frame, as inference does


def cross_validate(cfg: TrainConfig, takes: list[TakeArrays], folds: list[list[str]],
                   on_epoch: EpochHook | None = None, on_fold: Callable[[int, dict], None] | None = None,
                   keep: dict[str, np.ndarray] | None = None, lower: np.ndarray | None = None,
                   features: dict | None = None, start: Path | None = None) -> dict:
    """Scores of `cfg` over the folds: per fold, and their mean and spread of RMSE / mean-pose RMSE, and the motion
    of the out-of-fold predictions over the mouth channels `lower` (with `keep`, those predictions by take id);
    `features`: the shards' feature params, `start`: the pretrained checkpoint every fold starts from (fold_score)."""
    by_id = {t.take: t for t in takes}
    ids = [t.take for t in takes]
    scores, preds = [], ({} if keep is None else keep)
    for i, fold in enumerate(folds):
        held = [by_id[t] for t in fold]
        rest = [by_id[t] for t in without(ids, fold)]
        with tempfile.TemporaryDirectory(prefix="a2f-cv-") as tmp:
            hook = (lambda epoch, ratio, i=i: on_epoch(i, epoch, ratio)) if on_epoch else None
            score = {"fold": i, "held_out": fold, **fold_score(cfg, rest, held, Path(tmp), hook, preds, features, start)}
        scores.append(score)
        if on_fold is not None:
            on_fold(i, score)
    held_all = [by_id[t] for f in folds for t in f]
    return {**summarise(scores), "motion": take_medians([motion_of([preds[t.take]], [t], lower) for t in held_all])}


def take_medians(per_take: list[dict]) -> dict:
    """Each motion statistic's median over the held-out takes (a take's own figure is what a test take shows: pooled,
    takes that move different channels would lower r), and the takes it rests on."""
    from . import motion

    out = motion.rounded(motion.medians(dict(enumerate(per_take)), list(range(len(per_take)))))
    out["takes"] = out.pop("channels")
    return out


def motion_of(preds: list[np.ndarray], takes: list[TakeArrays], lower: np.ndarray | None = None) -> dict:
    """Medians of r, std ratio and p99 ratio over the mouth channels (`lower`, the rig's lower-face mask; None: all)
    that move (truth std > MOTION_STD) of the takes."""
    from . import motion
    from .tables import MOTION_STD

    width = takes[0].targets.shape[1] if takes else 0
    per = {j: motion.channel_stats(preds, takes, j) for j in range(width)}
    mouth = None if lower is None else {j for j in range(width) if lower[j]}
    return motion.rounded(motion.summary(per, {j: motion.truth_std(takes, j) for j in range(width)}, MOTION_STD, mouth))


def summarise(scores: list[dict]) -> dict:
    """Mean and spread (population std) of the folds' ratios, as a gain below the mean pose."""
    ratios = [s["ratio"] for s in scores]
    mean = float(np.mean(ratios)) if ratios else math.nan
    return {"folds": scores, "ratio_mean": round(mean, 6), "ratio_std": round(float(np.std(ratios)), 6),
            "gain_mean": round(1.0 - mean, 6), "gain_min": round(1.0 - max(ratios), 6) if ratios else math.nan,
            "gain_max": round(1.0 - min(ratios), 6) if ratios else math.nan}
