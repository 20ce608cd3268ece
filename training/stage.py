"""The `train` stage: one model for one actor per item (`F/bilstm_attn_256`, `M/hmm`, `F/mean_pose`, ...)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from dataset.shards.loader import TakeArrays, load_takes, read_manifest, shards_key

from .items import parse_item, profile, take_cache
from .trainer import TrainConfig, config, mean_pose, recorded, settings_key, train

__all__ = ["actor_subsets", "fit_item", "parse_item", "profile", "run"]


def actor_subsets(manifest: dict, actor: str) -> list[str]:
    """The subsets whose takes are the actor's, as the shards' manifest records them."""
    return sorted(s for s, rec in (manifest.get("subsets") or {}).items() if rec["actor"] == actor)


RESUME_KEY = "shards.key"


def claim(work: Path, inputs: str, log) -> None:
    """Keep a resume folder only if it was filled from the same `inputs` (what the run trains on and with, as text;
    the folder keeps its hash); else start afresh (new takes, other splits or settings)."""
    key = hashlib.sha256(inputs.encode()).hexdigest()[:32]
    marker = work / RESUME_KEY
    if work.exists() and (not marker.is_file() or marker.read_text(encoding="utf-8").strip() != key):
        import shutil

        log(f"{work}: checkpoints of a killed run on other shards or settings: starting afresh")
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    marker.write_text(key + "\n", encoding="utf-8")


def _splits(shards: Path, actor: str) -> tuple[list[TakeArrays], list[TakeArrays], dict]:
    manifest = read_manifest(shards)
    cache = take_cache(shards.parent)  # shards/ sits in its workspace
    subsets = actor_subsets(manifest, actor)
    if not subsets:
        known = sorted({r["actor"] for r in (manifest.get("subsets") or {}).values()})
        raise ValueError(f"{shards}: no subset of actor {actor} (actors: {', '.join(known) or 'none'})")
    train_takes = load_takes(shards, subsets, "train", cache)
    val_takes = load_takes(shards, subsets, "validation", cache)
    if not train_takes:
        raise ValueError(f"{shards}: no training takes for actor {actor} ({', '.join(subsets)})")
    rig = manifest["rigs"][manifest["subsets"][subsets[0]]["rig"]]
    return train_takes, val_takes, {"rig": rig, "features": manifest["features"], "subsets": subsets,
                                    "key": shards_key(manifest)}


def _fit_baseline(kind: str, takes: list[TakeArrays], out: Path, channels: np.ndarray, settings: dict[str, Any]) -> dict:
    """The mean pose or the HMM on `takes`."""
    if kind == "mean_pose":
        mean = mean_pose(takes)
        np.savez(out / "mean_pose.npz", mean=mean.astype(np.float32), channels=channels)
        return {"model": kind, "frames": int(sum(t.valid.sum() for t in takes))}
    if kind == "ridge":
        return _fit_ridge(takes, out, channels, settings)
    from .models.hmm import HMMBaseline

    hs = settings.get("hmm") or {}
    n_mfcc = int(hs.get("audio_features", 13))
    audio = np.concatenate([t.features[t.valid, :n_mfcc] for t in takes])
    visual = np.concatenate([t.targets[t.valid] for t in takes]) / 100.0
    lengths = [int(t.valid.sum()) for t in takes]
    model = HMMBaseline.fit(audio, visual, lengths, n_states=int(hs.get("states", 12)),
                            n_components=int(hs.get("components", 8)), seed=int(settings.get("seed", 0)))
    model.save(out / "hmm.npz", channels)
    return {"model": kind, "states": len(model.startprob)}


def _fit_ridge(takes: list[TakeArrays], out: Path, channels: np.ndarray, settings: dict[str, Any]) -> dict:
    """Ridge regression on a stacked window, its regularisation chosen by folds of the takes."""
    from .folds import take_folds
    from .models import ridge

    rs = settings.get("ridge") or {}
    ids = [t.take for t in takes]
    folds = take_folds(ids, int(rs.get("folds", 4))) if len(ids) >= 2 else []
    index = {t: i for i, t in enumerate(ids)}
    model, table = ridge.fit([t.features for t in takes], [t.targets / 100.0 for t in takes], [t.valid for t in takes],
                             [[index[t] for t in f] for f in folds], context=int(rs.get("context", 10)))
    model.save(out / "ridge.npz", channels)
    return {"model": "ridge", "context": model.context, "alpha": model.alpha, "folds": folds, "cv": table}


def _fit_network(cfg: TrainConfig, train_takes: list[TakeArrays], val_takes: list[TakeArrays], work: Path,
                 meta: dict, log, progress, start: Path | None = None) -> tuple[dict, Path]:
    """Train with early stopping on the validation takes; with `refit`, then afresh on train + validation takes
    for the epoch count validation chose; with `ensemble` N, N such networks from seeds seed .. seed + N - 1; every
    run starts from the pretrained checkpoint `start` when given. Returns the summary and the folder holding best.pt
    and last.pt."""
    if cfg.output_gain not in ("none", "validation"):
        raise ValueError(f"params.yaml: output_gain: {cfg.output_gain!r} is not none or validation")
    if cfg.output_gain == "validation" and cfg.motion > 0:
        raise ValueError("params.yaml: output_gain: validation and motion both scale the output's motion; turn one off")
    if not (cfg.refit and val_takes) and cfg.ensemble <= 1:
        work.mkdir(parents=True, exist_ok=True)
        summary = train(cfg, train_takes, val_takes, work, progress=progress, log=log, meta=meta, start=start)
        gains = _gains(cfg, work, train_takes, val_takes, log)
        _set_gains([work], gains)
        return {**summary, **({"output_gain": _gain_summary(gains)} if gains is not None else {})}, work
    select = work / "select"
    select.mkdir(parents=True, exist_ok=True)
    n = max(cfg.ensemble, 1)
    refit = bool(cfg.refit and val_takes)
    plan = _Plan(progress, cfg.epochs * (1 + (n if refit else n - 1)))
    chosen = train(cfg, train_takes, val_takes, select, progress=plan.phase(), log=log, meta=meta, start=start)
    gains = _gains(cfg, select, train_takes, val_takes, log)
    if gains is not None:
        chosen = {**chosen, "output_gain": _gain_summary(gains)}
    epochs = max(int(chosen["best_epoch"]), 1) if refit else cfg.epochs
    plan.settle(chosen["epochs"], (n if refit else n - 1) * epochs)
    folders, summaries = [], []
    for i in range(n):
        member = replace(cfg, seed=cfg.seed + i)
        if refit:
            log(f"refit {i + 1}/{cfg.ensemble}: seed {member.seed}, {epochs} epochs (chosen on validation), "
                f"{len(train_takes) + len(val_takes)} takes")
            folder = work / f"refit-{i}"
            folder.mkdir(parents=True, exist_ok=True)
            summaries.append(train(replace(member, epochs=epochs, patience=epochs + 1), train_takes + val_takes, [], folder,
                                   progress=plan.phase(), log=log, meta=meta, keep_last=True, start=start))
        elif i == 0:
            folder, summaries = select, [chosen]
        else:
            folder = work / f"member-{i}"
            folder.mkdir(parents=True, exist_ok=True)
            summaries.append(train(member, train_takes, val_takes, folder, progress=plan.phase(), log=log, meta=meta,
                                   start=start))
        folders.append(folder)
    _set_gains(folders, gains)
    if len(folders) == 1:
        return {**summaries[0], "selected_on_validation": chosen}, folders[0]
    return {"members": summaries, "selected_on_validation": chosen}, _combine(folders, select, work / "ensemble", cfg)


def _gains(cfg: TrainConfig, folder: Path, train_takes: list[TakeArrays], val_takes: list[TakeArrays], log) -> np.ndarray | None:
    """Per-channel output gains fitted on the validation takes by the network in `folder` (None: not asked or no takes)."""
    if cfg.output_gain != "validation" or not val_takes:
        return None
    from .gain import fit_gains
    from .infer import Animator
    from .inputs import inputs
    from .trainer import predict_takes

    a = Animator.load(folder / "best.pt")
    preds = predict_takes(a.net, inputs(val_takes, a.kind), a.mean, a.std, window=cfg.window, future=a.future)
    mean = mean_pose(train_takes)
    gains = fit_gains([np.clip(p[t.valid], 0, 1) for p, t in zip(preds, val_takes)],
                      [t.targets[t.valid] / 100.0 for t in val_takes], [t.mask[t.valid] for t in val_takes], mean)
    log(f"output gain fitted on {len(val_takes)} validation take(s): median {float(np.median(gains)):.2f}, "
        f"max {float(gains.max()):.2f} over {int((gains > 1).sum())} channel(s)")
    return gains


def _gain_summary(gains: np.ndarray) -> dict:
    return {"median": round(float(np.median(gains)), 4), "max": round(float(gains.max()), 4),
            "channels_above_1": int((gains > 1).sum())}


def _set_gains(folders: list[Path], gains: np.ndarray | None) -> None:
    """Write the gains into each network's checkpoints (best.pt and last.pt), as the output_gain buffer."""
    if gains is None:
        return
    import torch

    from . import checkpoint as ckpt

    for folder in folders:
        for name in ("best.pt", "last.pt"):
            if (folder / name).is_file():
                record = ckpt.load(folder / name)
                record["model"]["output_gain"] = torch.from_numpy(np.asarray(gains, np.float32))
                ckpt.save(folder / name, record)


class _Plan:
    """Progress of a multi-run fit as one count of epochs: done so far over all runs, of the runs planned."""

    def __init__(self, progress, total: int) -> None:
        self.progress, self.total, self.offset, self.current = progress, total, 0, 0

    def phase(self):
        """A progress callback for the next run, adding the epochs of the runs before it."""
        self.offset += self.current
        self.current = 0

        def report(event: dict) -> None:
            self.current = event["epochs"]
            if self.progress:
                self.progress({**event, "epoch": self.offset + event["epoch"], "epochs": self.total})
        return report

    def settle(self, ran: int, rest: int) -> None:
        """The first run ran `ran` epochs (it may stop early); `rest` more are planned."""
        self.current = ran
        self.total = ran + rest


def _combine(folders: list[Path], select: Path, out: Path, cfg: TrainConfig) -> Path:
    """One checkpoint holding every member (an Ensemble's state), with the selection run's curves."""
    from . import checkpoint as ckpt

    records = [ckpt.load(f / "best.pt") for f in folders]
    record = dict(records[0])
    record["model"] = {f"members.{i}.{k}": v for i, r in enumerate(records) for k, v in r["model"].items()}
    record.update(members=len(records), config=recorded(cfg), history=ckpt.load(select / "best.pt")["history"])
    record.pop("optimizer", None)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("best.pt", "last.pt"):
        ckpt.save(out / name, record)
    return out


def fit_item(item: str, shards: Path, out: Path, settings: dict[str, Any], log=print, progress=None,
             workdir: Path | None = None, pretrained: Path | None = None) -> dict:
    """Train the item's model into `out` and return its summary (also written as summary.json).

    Networks checkpoint into `workdir` (default `out`), which outlives a killed run so that training
    resumes from its last epoch; best.pt and last.pt are copied into `out` at the end. With the profile's
    `refit`, every model (baselines too) ends fitted on the training and validation takes. A network the pretrain
    stage made a checkpoint for in `pretrained` (same kind and size) starts from it.
    """
    actor, kind, hidden = parse_item(item)
    train_takes, val_takes, info = _splits(shards, actor)
    channels = np.array(info["rig"]["channels"])
    refit = bool(settings.get("refit"))
    fitted_on = train_takes + val_takes if refit else train_takes
    if kind in ("mean_pose", "hmm", "ridge"):
        summary = _fit_baseline(kind, fitted_on, out, channels, settings)
    else:
        from .inputs import inputs

        inputs(train_takes + val_takes, kind, str(shards))  # MissingInput names the shards before any training
        from .start import checkpoint_for, provenance

        cfg = config(kind, hidden, settings)
        start = checkpoint_for(pretrained, kind, cfg.hidden)
        origin = {"pretrained": provenance(start)} if start is not None else {}
        work = workdir or out
        if workdir is not None:  # a killed run resumes only on the same shards, settings and start
            key = f"{info['key']}:{json.dumps({**settings_key(asdict(cfg)), **origin}, sort_keys=True)}"
            claim(workdir, key, log)
        result, folder = _fit_network(cfg, train_takes, val_takes, work, {"rig": info["rig"], "features": info["features"],
                                                                           **origin}, log, progress, start)
        summary = {"model": kind, "hidden": hidden, **origin, **result}
        if folder != out:
            import shutil

            for name in ("best.pt", "last.pt"):
                shutil.copy2(folder / name, out / name)
    summary.update({"actor": actor, "subsets": info["subsets"], "rig": info["rig"]["name"], "refit": refit,
                    "fitted_on": [t.take for t in fitted_on], "train_takes": [t.take for t in train_takes],
                    "validation_takes": [t.take for t in val_takes]})
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary


def settings_for(params: dict[str, Any], actor: str, tuned: Path | None, log=print) -> dict[str, Any]:
    """The profile's settings, under what the tune stage chose for the actor, under the actor's own (which win)."""
    from .tune import chosen, explicit

    found, own = chosen(tuned, actor), explicit(params, actor)
    if found:
        log(f"{actor}: settings chosen by the tune stage: {found}")
    overridden = sorted(k for k in found if k in own and own[k] != found[k])
    if overridden:
        log(f"{actor}: train.actors.{actor} sets {', '.join(overridden)}: the actor's settings win over the search")
    return {**profile(params), **found, **own}


def run(params: dict[str, Any], ctx) -> None:
    """Pipeline stage: train one model for one actor on the shards."""
    settings = settings_for(params, parse_item(ctx.item)[0], ctx.deps[1] if len(ctx.deps) > 1 else None, ctx.log.info)
    pretrained = ctx.deps[2] if len(ctx.deps) > 2 else None
    from .start import missing_stage

    note = missing_stage(params, pretrained)
    if note:
        ctx.log.info(note)

    from .tensorboard import Board

    board = Board(ctx.root / "logs" / "tensorboard" / ctx.item, log=ctx.log.info)

    def progress(event: dict) -> None:
        if event.get("epoch_end"):
            board.epoch(event)
        ctx.progress(event["epoch"] - 1 + event["step"] / max(event["steps"], 1), event["epochs"], "epochs")

    import shutil

    workdir = ctx.root / ".a2f" / "resume" / "train" / ctx.item  # survives a kill; the out folder does not
    try:
        summary = fit_item(ctx.item, ctx.deps[0], ctx.outs[0], settings, log=ctx.log.info, progress=progress,
                           workdir=workdir, pretrained=pretrained)
    finally:
        board.close()
    shutil.rmtree(workdir, ignore_errors=True)
    ctx.log.info("trained %s: %s", ctx.item, summary)
