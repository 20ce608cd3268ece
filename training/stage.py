"""The `train` stage: one model for one actor per item (`F/bilstm_attn_256`, `M/hmm`, `F/mean_pose`, ...)."""

from __future__ import annotations

import json
import re
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from dataset.loader import TakeArrays, load_takes

from .trainer import ACTORS, TrainConfig, train

_ITEM = re.compile(r"^(?P<actor>[FM])/(?P<model>mean_pose|hmm|lstm|bilstm_attn)(?:_(?P<hidden>\d+))?$")


def parse_item(item: str) -> tuple[str, str, int | None]:
    """Actor, model kind and hidden size of an item like 'F/bilstm_attn_256'."""
    m = _ITEM.match(item or "")
    if not m:
        raise ValueError(f"params.yaml: train.models: '{item}' is not ACTOR/MODEL (F|M / mean_pose, hmm, lstm_H, bilstm_attn_H)")
    hidden = int(m.group("hidden")) if m.group("hidden") else None
    if m.group("model") in ("lstm", "bilstm_attn") and hidden is None:
        raise ValueError(f"params.yaml: train.models: '{item}' needs a hidden size, e.g. {item}_256")
    return m.group("actor"), m.group("model"), hidden


def profile(params: dict[str, Any]) -> dict[str, Any]:
    """The active training profile's settings."""
    cfg = params["train"]
    name = cfg["profile"]
    profiles = cfg.get("profiles") or {}
    if name not in profiles:
        raise ValueError(f"params.yaml: train.profile: '{name}' is not one of {', '.join(profiles)}")
    return dict(profiles[name])


def _splits(shards: Path, actor: str) -> tuple[list[TakeArrays], list[TakeArrays]]:
    subsets = list(ACTORS[actor])
    train_takes = load_takes(shards, subsets, "train")
    val_takes = load_takes(shards, subsets, "validation")
    if not train_takes:
        raise ValueError(f"{shards}: no training takes for actor {actor} ({', '.join(subsets)})")
    return train_takes, val_takes


def fit_item(item: str, shards: Path, out: Path, settings: dict[str, Any], log=print, progress=None,
             workdir: Path | None = None) -> dict:
    """Train the item's model into `out` and return its summary (also written as summary.json).

    Networks checkpoint into `workdir` (default `out`), which outlives a killed run so that training
    resumes from its last epoch; best.pt and last.pt are copied into `out` at the end.
    """
    actor, kind, hidden = parse_item(item)
    train_takes, val_takes = _splits(shards, actor)
    if kind == "mean_pose":
        mean = np.concatenate([t.targets[t.valid] for t in train_takes]).mean(axis=0) / 100.0
        np.save(out / "mean_pose.npy", mean.astype(np.float32))
        summary = {"model": kind, "frames": int(sum(t.valid.sum() for t in train_takes))}
    elif kind == "hmm":
        from .models.hmm import HMMBaseline

        hs = settings.get("hmm") or {}
        n_mfcc = int(hs.get("audio_features", 13))
        audio = np.concatenate([t.features[t.valid, :n_mfcc] for t in train_takes])
        visual = np.concatenate([t.targets[t.valid] for t in train_takes]) / 100.0
        lengths = [int(t.valid.sum()) for t in train_takes]
        model = HMMBaseline.fit(audio, visual, lengths, n_states=int(hs.get("states", 12)),
                                n_components=int(hs.get("components", 8)), seed=int(settings.get("seed", 0)))
        model.save(out / "hmm.npz")
        summary = {"model": kind, "states": len(model.startprob)}
    else:
        known = {f.name for f in fields(TrainConfig)}
        cfg = TrainConfig(model=kind, hidden=hidden, **{k: v for k, v in settings.items() if k in known and k not in ("model", "hidden")})
        work = workdir or out
        work.mkdir(parents=True, exist_ok=True)
        summary = {"model": kind, "hidden": hidden, **train(cfg, train_takes, val_takes, work, progress=progress, log=log)}
        if work != out:
            import shutil

            for name in ("best.pt", "last.pt"):
                shutil.copy2(work / name, out / name)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary


def run(params: dict[str, Any], ctx) -> None:
    """Pipeline stage: train one model for one actor on the shards."""
    settings = profile(params)

    def progress(event: dict) -> None:
        ctx.progress(event["epoch"] - 1 + event["step"] / max(event["steps"], 1), event["epochs"], "epochs")

    import shutil

    workdir = ctx.root / ".a2f" / "resume" / "train" / ctx.item  # survives a kill; the out folder does not
    summary = fit_item(ctx.item, ctx.deps[0], ctx.outs[0], settings, log=ctx.log.info, progress=progress,
                       workdir=workdir)
    shutil.rmtree(workdir, ignore_errors=True)
    ctx.log.info("trained %s: %s", ctx.item, summary)
