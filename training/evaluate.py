"""The `evaluate` stage: held-out RMSE per set and model in Table 1's shape (simulated and real sets apart)."""

from __future__ import annotations

import json
from pathlib import Path
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from capture.rigs import Rig, mapping
from dataset.shards.loader import TakeArrays, load_takes, read_manifest

from . import motion
from .tables import MOTION_STD, PAPER_TABLE1, SETS, paper_rows
from .trainer import predict_takes, rmse

MOVING_STD = 0.01  # a channel "moves" on a take set when its truth's std (0-1 scale) is above this


def model_key(model_dir: Path) -> str:
    """Report key of a model folder: its full name (mean_pose, hmm, lstm_256, bilstm_attn_256...)."""
    return model_dir.name


@dataclass
class Model:
    """A trained model folder: its report key, rig, and a function from takes to (frames, channels) on 0-1."""

    key: str
    actor: str
    rig: Rig
    predict: Callable[[list[TakeArrays]], list[np.ndarray]]


def load_model(model_dir: Path, rig: Rig) -> Model:
    """Any trained model folder (mean pose, HMM or network) of an actor whose shards are on `rig`."""
    key, actor = model_key(model_dir), model_dir.parent.name
    if (model_dir / "mean_pose.npz").is_file():
        with np.load(model_dir / "mean_pose.npz", allow_pickle=False) as z:
            mean = z["mean"]
        return Model(key, actor, rig, lambda takes: [np.tile(mean, (len(t.valid), 1)) for t in takes])
    if (model_dir / "hmm.npz").is_file():
        from .models.hmm import HMMBaseline

        hmm = HMMBaseline.load(model_dir / "hmm.npz")
        return Model(key, actor, rig, lambda takes: [np.clip(hmm.predict(t.features[:, : hmm.n_audio]), 0, 1) for t in takes])
    if (model_dir / "ridge.npz").is_file():
        from .models.ridge import Ridge

        lin = Ridge.load(model_dir / "ridge.npz")
        return Model(key, actor, rig, lambda takes: [np.clip(lin.predict(t.features), 0, 1) for t in takes])
    from .infer import Animator

    from .inputs import inputs

    a = Animator.load(model_dir / "best.pt")
    return Model(key, actor, a.rig, lambda takes: [a.finish(np.clip(p, 0, 1)) for p in predict_takes(
        a.net, inputs(takes, a.kind, f"the shards scored by {model_dir.parent.name}/{model_dir.name}"), a.mean, a.std,
        window=a.params.window_frames, future=a.future)])  # restored over every frame, as `a2f infer` does


def _models(models: Path, manifest: dict) -> dict[str, list[Model]]:
    """Trained models by actor, each on the rig of that actor's shards."""
    rig_of_actor = {rec["actor"]: rec["rig"] for rec in manifest["subsets"].values()}
    out: dict[str, list[Model]] = {}
    for actor_dir in sorted(p for p in models.glob("*") if p.is_dir()):
        rig_name = rig_of_actor.get(actor_dir.name)
        if rig_name is None:
            continue
        rig = Rig.from_dict(manifest["rigs"][rig_name], "shards manifest")
        for model_dir in sorted(p for p in actor_dir.glob("*") if (p / "summary.json").is_file()):
            out.setdefault(actor_dir.name, []).append(load_model(model_dir, rig))
    return out


def moving(takes: list[TakeArrays]) -> np.ndarray:
    """Channels whose recorded truth moves (std above MOVING_STD on the 0-1 scale) over some takes."""
    stack = np.concatenate([t.targets[t.valid] / 100.0 for t in takes])
    rec = np.logical_or.reduce([t.mask.any(axis=0) for t in takes])
    return rec & (stack.std(axis=0) > MOVING_STD)


def _score_set(model: Model, takes: list[TakeArrays], chans: np.ndarray) -> tuple[float, dict, dict, dict, np.ndarray]:
    """RMSE of a model on a set, per moving channel its RMSE and motion statistics, their medians, its first prediction."""
    preds = model.predict(takes)
    width = takes[0].targets.shape[1]
    names = {int(j): model.rig.channels[j] for j in np.flatnonzero(chans)}
    per = {c: round(rmse(preds, takes, np.eye(width, dtype=bool)[j]), 5) for j, c in names.items()}
    moves = {c: motion.channel_stats(preds, takes, j) for j, c in names.items()}
    mouth = {c for j, c in names.items() if model.rig.regions[j] == "lower"}  # the rig's lower face: mouth and jaw
    summary = motion.summary(moves, {c: motion.truth_std(takes, j) for j, c in names.items()}, MOTION_STD, mouth)
    return (round(rmse(preds, takes), 5), per, {c: motion.rounded(v) for c, v in moves.items()}, motion.rounded(summary),
            preds[0])


def _external(models: dict[str, list[Model]], takes: list[TakeArrays], rig: Rig) -> dict[str, float]:
    """Scores of every model whose rig shares channels with `rig`, on the shared lower-face channels."""
    out = {}
    for actor, ms in models.items():
        for m in ms:
            pairs = [(i, j) for i, j in mapping(m.rig, rig) if rig.regions[j] == "lower"]
            if not pairs:
                continue
            src, dst = [i for i, _ in pairs], [j for _, j in pairs]
            preds = []
            for p in m.predict(takes):
                full = np.zeros((len(p), rig.width), np.float32)
                full[:, dst] = p[:, src]
                preds.append(full)
            chans = np.zeros(rig.width, bool)
            chans[dst] = True
            out[f"{actor}/{m.key}"] = round(rmse(preds, takes, chans), 5)
    return out


def evaluate(shards: Path, models: Path) -> tuple[dict[str, Any], dict]:
    """RMSE per model and held-out set (simulated and real sets apart), and the predictions used for the plots.

    A set is scored on its rig's recorded channels by its own actor's models. Subsets of an actor with no
    model (e.g. a real capture added with `--split test`) are scored whole by every model sharing channels.
    """
    manifest = read_manifest(shards)
    trained = _models(models, manifest)
    tables: dict[str, dict[str, dict[str, float]]] = {"simulated": {}, "real": {}}
    per_channel: dict[str, dict[str, dict[str, float]]] = {}
    moving_stats: dict[str, dict[str, dict[str, dict]]] = {}
    motion_summary: dict[str, dict[str, dict]] = {}
    external: dict[str, dict[str, float]] = {}
    kept: dict = {}
    for subset in _set_order(manifest["subsets"]):
        rec = manifest["subsets"][subset]
        rig = Rig.from_dict(manifest["rigs"][rec["rig"]], "shards manifest")
        if rec["actor"] not in trained:
            takes = load_takes(shards, [subset])
            external[subset] = _external(trained, takes, rig) if takes else {}
            continue
        takes = load_takes(shards, [subset], "test")
        if not takes:
            continue  # sets with no test takes are left out, not zero
        table = tables["simulated" if rec["simulated"] else "real"]
        chans = moving(takes)
        for m in trained[rec["actor"]]:
            score, per, moves, summary, first = _score_set(m, takes, chans)
            table.setdefault(m.key, {})[subset], per_channel.setdefault(m.key, {})[subset] = score, per
            moving_stats.setdefault(m.key, {})[subset], motion_summary.setdefault(m.key, {})[subset] = moves, summary
            kept.setdefault(subset, {"take": takes[0], "rig": rig, "preds": {}})["preds"][m.key] = first
    for table in tables.values():
        for row in table.values():
            row["mean"] = round(float(np.mean([v for k, v in row.items() if k != "mean"])), 5)
    report = {"units": "0-1", "models": tables["simulated"], "real": tables["real"],
              "table1": paper_rows(tables["simulated"]), "table1_real": paper_rows(tables["real"]), "per_channel": per_channel,
              "motion": moving_stats, "motion_summary": motion_summary, "external": external,
              "subsets": manifest["subsets"], "splits": manifest["splits"],
              "pinned": manifest.get("pinned", []), "paper_table1_reference": PAPER_TABLE1,
              "note": "RMSE over all valid frames of each set's held-out test takes, on its rig's recorded channels "
                      "(F sets record the lower face); per_channel lists the channels that move (truth std > 0.01). "
                      "motion gives, for the same channels, Pearson r between prediction and truth and the prediction's "
                      "std and 99th percentile over the truth's (a timid face has a low RMSE but ratios far below 1); "
                      "motion_summary their medians over the lower-face (mouth and jaw) channels whose truth std > 0.05 "
                      "(all channels above it when no lower-face one is; all of per_channel's when none is)."}
    return report, kept


def _set_order(subsets: dict) -> list[str]:
    return [s for s in SETS if s in subsets] + sorted(s for s in subsets if s not in SETS)


def run(params: dict, ctx) -> None:
    """Pipeline stage: write reports/rmse.{md,json,png}, curve plots, loss curves and preview.mp4."""
    models, shards, aligned = ctx.deps[0], ctx.deps[1], ctx.deps[2]
    out = ctx.outs[0]
    from .report import markdown, plots, preview

    from dataset.qa.stage import read_verdicts

    from .site import write

    report, kept = evaluate(shards, models)
    qa_doc = read_verdicts(ctx.deps[3]) if len(ctx.deps) > 3 else None
    if qa_doc:
        report["qa"] = qa_doc["summary"]
    if len(ctx.deps) > 4:  # the tune stage's cross-validated estimates, per actor
        from .estimates import read_estimates

        report["estimates"] = read_estimates(ctx.deps[4])
    (out / "rmse.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    (out / "rmse.md").write_text(markdown(report), encoding="utf-8")
    plots(report, kept, models, out)
    if (params.get("evaluate") or {}).get("preview", True):
        preview(kept, report, aligned, out)
        from .preview_real import preview_real

        preview_real(kept, report, aligned, out)
    write(out, report, read_manifest(shards), qa_doc)
    ctx.log.info("evaluated %d models; report page %s", len(report["models"]), "reports/index.html")
