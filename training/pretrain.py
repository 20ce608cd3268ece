"""The `pretrain` stage: networks trained on synthetic speech (capture/sim/corpus.py), where every actor's network of
the same kind and size starts (all but its output layer, whose channels are the actor's rig)."""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from dataset.features.mfcc import FeatureParams
from dataset.shards.loader import TakeArrays

from .items import parse_item, profile

SUMMARY = "pretrain.json"
DEFAULTS = {"models": [], "minutes": 30.0, "epochs": 20, "language": "mix", "band_hz": 8000.0, "seed": 0}
KINDS = ("bilstm_attn", "lstm")  # the kinds that read MFCCs through a BiLSTM: what a start carries over


def spec(params: dict[str, Any]) -> dict[str, Any]:
    """The profile's `pretrain` settings over the defaults, checked (one line naming the field otherwise)."""
    from capture.sim.corpus import check_language

    name = f"params.yaml: train.profiles.{(params.get('train') or {}).get('profile')}.pretrain"
    raw = profile(params).get("pretrain") or {}
    if not isinstance(raw, dict):
        raise ValueError(f"{name}: expected a mapping ({', '.join(DEFAULTS)})")
    unknown = sorted(set(raw) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"{name}.{unknown[0]}: unknown key ({', '.join(DEFAULTS)})")
    out = {**DEFAULTS, **raw}
    if not isinstance(out["models"], list):
        raise ValueError(f"{name}.models: expected a list of networks such as [bilstm_attn_32]")
    names = [f"{kind}_{hidden}" for kind, hidden in (network(m, f"{name}.models") for m in out["models"])]
    if len(set(names)) < len(names):
        raise ValueError(f"{name}.models: {next(n for n in names if names.count(n) > 1)} is listed twice")
    out["models"] = names  # as the train stage names them: bilstm_attn_032 is bilstm_attn_32
    _number(out, "minutes", name, 0.1, 600.0)
    _number(out, "band_hz", name, 1000.0, 22050.0, optional=True)
    for key, low in (("epochs", 1), ("seed", 0)):
        if isinstance(out[key], bool) or not isinstance(out[key], int) or out[key] < low:
            raise ValueError(f"{name}.{key}: {out[key]!r} is not a whole number >= {low}")
    out["language"] = check_language(out["language"], f"{name}.language")
    return out


def network(model: object, where: str = "pretrain.models") -> tuple[str, int]:
    """Kind and size of a network name such as bilstm_attn_32; ValueError in one line naming `where` otherwise."""
    try:
        _, kind, hidden = parse_item(f"net/{model}")
    except ValueError:
        kind, hidden = None, None
    if kind not in KINDS or hidden is None:
        raise ValueError(f"{where}: {model!r} is not a network of kind {' or '.join(KINDS)} with its size, e.g. bilstm_attn_32")
    return kind, hidden


def _number(out: dict, key: str, name: str, low: float, high: float, optional: bool = False) -> None:
    value = out[key]
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
        raise ValueError(f"{name}.{key}: {value!r} is not a number in {low:g}-{high:g}" + (" (or null)" if optional else ""))
    out[key] = float(value)


def corpus(s: dict[str, Any], p: FeatureParams) -> list[TakeArrays]:
    """The corpus takes as the shards would hold them: speech through the `band_hz` band, the features of `p`."""
    from capture.sim.corpus import TAKE_SECONDS, corpus_take

    return [_arrays(corpus_take(s["language"], i, s["seed"]), s["band_hz"], p)
            for i in range(max(2, round(s["minutes"] * 60 / TAKE_SECONDS)))]


def _arrays(take, band_hz: float | None, p: FeatureParams) -> TakeArrays:
    import soxr

    from dataset.features.mfcc import mfcc
    from dataset.rates import SAMPLE_RATE, SAMPLES_PER_FRAME

    audio = take.audio
    if band_hz is not None and 2 * band_hz < take.rate:  # as a recording at twice the band would hold it
        audio = soxr.resample(audio, take.rate, int(2 * band_hz), quality="HQ")
        rate = int(2 * band_hz)
    else:
        rate = take.rate
    audio = soxr.resample(audio, rate, SAMPLE_RATE, quality="HQ")
    n = min(len(take.curves), len(audio) // SAMPLES_PER_FRAME)
    feats = mfcc(audio[: n * SAMPLES_PER_FRAME], n, p)
    mask = np.repeat(take.recorded[None, :], n, axis=0)
    return TakeArrays(f"corpus/{take.name}", "corpus", feats, take.curves[:n], mask, np.ones(n, bool))


def run(params: dict[str, Any], ctx) -> None:
    """Pipeline stage: pretrain the profile's `pretrain.models` on the synthetic corpus."""
    s = spec(params)
    out = ctx.outs[0]
    summary: dict[str, Any] = {"pretrain_version": 1, **s, "models": {}}
    if s["models"]:
        p = FeatureParams(**(params.get("features") or {}))
        takes = corpus(s, p)
        minutes = sum(len(t.valid) for t in takes) / 1800
        ctx.log.info("corpus: %d takes, %.1f min (%s), through %s", len(takes), minutes, s["language"],
                     f"a {s['band_hz']:g} Hz band" if s["band_hz"] else "the voices' full band")
        summary["corpus"] = {"takes": len(takes), "minutes": round(minutes, 2), "validation": takes[0].take}
        for i, model in enumerate(s["models"]):
            summary["models"][model] = _pretrain_one(params, s, model, takes, p, ctx, i)
    (out / SUMMARY).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    ctx.log.info("pretrained %s", ", ".join(summary["models"]) or "nothing (the profile's pretrain.models is empty)")


def _pretrain_one(params: dict[str, Any], s: dict[str, Any], model: str, takes: list[TakeArrays], p: FeatureParams,
                  ctx, index: int) -> dict[str, Any]:
    """Train one network on the corpus into pretrained/<model>/best.pt (resumable in .a2f/resume/pretrain/)."""
    from .stage import claim
    from .trainer import config, settings_key, train

    kind, hidden = network(model)
    cfg = replace(config(kind, hidden, profile(params)), epochs=s["epochs"], patience=s["epochs"], ensemble=1,
                  refit=False, output_gain="none", tempo=None, motion=0.0, seed=s["seed"])
    work = ctx.root / ".a2f" / "resume" / "pretrain" / model  # survives a kill; the out folder does not
    key = json.dumps({"spec": s, "features": asdict(p), "config": settings_key(asdict(cfg))}, sort_keys=True)
    claim(work, key, ctx.log.info)

    def progress(event: dict) -> None:
        ctx.progress(index * s["epochs"] + event["epoch"] - 1 + event["step"] / max(event["steps"], 1),
                     s["epochs"] * len(s["models"]), "epochs")

    result = train(cfg, takes[1:], takes[:1], work, progress=progress, log=ctx.log.info, meta={"features": asdict(p)})
    (ctx.outs[0] / model).mkdir(parents=True, exist_ok=True)
    shutil.copy2(work / "best.pt", ctx.outs[0] / model / "best.pt")  # what a start reads
    shutil.rmtree(work, ignore_errors=True)
    return {"best_val": round(float(result["best_val"]), 6), "epochs": result["epochs"]}
