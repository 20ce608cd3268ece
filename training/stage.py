"""The `train` stage: one model for one actor per item (`F/bilstm_attn_256`, `M/hmm`, `F/mean_pose`, ...)."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from dataset.loader import TakeArrays, load_takes, read_manifest

from .items import parse_item, profile
from .trainer import TrainConfig, train

__all__ = ["actor_subsets", "fit_item", "parse_item", "profile", "run"]


def actor_subsets(manifest: dict, actor: str) -> list[str]:
    """The subsets whose takes are the actor's, as the shards' manifest records them."""
    return sorted(s for s, rec in (manifest.get("subsets") or {}).items() if rec["actor"] == actor)


def _splits(shards: Path, actor: str) -> tuple[list[TakeArrays], list[TakeArrays], dict]:
    manifest = read_manifest(shards)
    subsets = actor_subsets(manifest, actor)
    if not subsets:
        known = sorted({r["actor"] for r in (manifest.get("subsets") or {}).values()})
        raise ValueError(f"{shards}: no subset of actor {actor} (actors: {', '.join(known) or 'none'})")
    train_takes = load_takes(shards, subsets, "train")
    val_takes = load_takes(shards, subsets, "validation")
    if not train_takes:
        raise ValueError(f"{shards}: no training takes for actor {actor} ({', '.join(subsets)})")
    rig = manifest["rigs"][manifest["subsets"][subsets[0]]["rig"]]
    return train_takes, val_takes, {"rig": rig, "features": manifest["features"], "subsets": subsets}


def fit_item(item: str, shards: Path, out: Path, settings: dict[str, Any], log=print, progress=None,
             workdir: Path | None = None) -> dict:
    """Train the item's model into `out` and return its summary (also written as summary.json).

    Networks checkpoint into `workdir` (default `out`), which outlives a killed run so that training
    resumes from its last epoch; best.pt and last.pt are copied into `out` at the end.
    """
    actor, kind, hidden = parse_item(item)
    train_takes, val_takes, info = _splits(shards, actor)
    channels = np.array(info["rig"]["channels"])
    if kind == "mean_pose":
        mean = np.concatenate([t.targets[t.valid] for t in train_takes]).mean(axis=0) / 100.0
        np.savez(out / "mean_pose.npz", mean=mean.astype(np.float32), channels=channels)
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
        model.save(out / "hmm.npz", channels)
        summary = {"model": kind, "states": len(model.startprob)}
    else:
        known = {f.name for f in fields(TrainConfig)}
        cfg = TrainConfig(model=kind, hidden=hidden, **{k: v for k, v in settings.items() if k in known and k not in ("model", "hidden")})
        work = workdir or out
        work.mkdir(parents=True, exist_ok=True)
        summary = {"model": kind, "hidden": hidden, **train(cfg, train_takes, val_takes, work, progress=progress, log=log,
                                                          meta={"rig": info["rig"], "features": info["features"]})}
        if work != out:
            import shutil

            for name in ("best.pt", "last.pt"):
                shutil.copy2(work / name, out / name)
    summary.update({"actor": actor, "subsets": info["subsets"], "rig": info["rig"]["name"],
                    "train_takes": [t.take for t in train_takes], "validation_takes": [t.take for t in val_takes]})
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary


def run(params: dict[str, Any], ctx) -> None:
    """Pipeline stage: train one model for one actor on the shards."""
    settings = profile(params, parse_item(ctx.item)[0])

    def progress(event: dict) -> None:
        ctx.progress(event["epoch"] - 1 + event["step"] / max(event["steps"], 1), event["epochs"], "epochs")

    import shutil

    workdir = ctx.root / ".a2f" / "resume" / "train" / ctx.item  # survives a kill; the out folder does not
    summary = fit_item(ctx.item, ctx.deps[0], ctx.outs[0], settings, log=ctx.log.info, progress=progress,
                       workdir=workdir)
    shutil.rmtree(workdir, ignore_errors=True)
    ctx.log.info("trained %s: %s", ctx.item, summary)
