"""The `evaluate` stage: held-out RMSE per set and model in Table 1's shape, with plots and a preview video."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from capture import channels as C
from dataset.loader import TakeArrays, load_takes

from .trainer import ACTORS, predict_takes, rmse

PAPER_TABLE1 = {  # Tian, Yuan, Liu 2019, Table 1 (their data, for reference only)
    "hmm": {"mean": 0.3222, "F1": 0.2345, "F2": 0.2593, "F3": 0.3211, "F4": 0.4123, "M1": 0.3756, "M2": 0.3301},
    "lstm": {"mean": 0.3046, "F1": 0.2132, "F2": 0.2410, "F3": 0.2914, "F4": 0.4038, "M1": 0.3644, "M2": 0.3140},
    "bilstm_attn_128": {"mean": 0.2965, "F1": 0.1875, "F2": 0.2365, "F3": 0.2876, "F4": 0.3714, "M1": 0.3751, "M2": 0.3210},
    "bilstm_attn_256": {"mean": 0.2891, "F1": 0.1817, "F2": 0.2336, "F3": 0.2819, "F4": 0.3648, "M1": 0.3624, "M2": 0.3104},
    "bilstm_attn_512": {"mean": 0.2883, "F1": 0.1821, "F2": 0.2328, "F3": 0.2798, "F4": 0.3661, "M1": 0.3589, "M2": 0.3098},
}
ROW_ORDER = ["hmm", "lstm", "bilstm_attn_128", "bilstm_attn_256", "bilstm_attn_512", "mean_pose"]
LABELS = {"hmm": "HMM", "lstm": "LSTM", "mean_pose": "mean pose"}
PLOT_CHANNELS = ("JawOpen", "LipsPucker", "MouthSmile_L", "EyeBlink_L")
SETS = ("F1", "F2", "F3", "F4", "M1", "M2")


def model_key(model_dir: Path) -> str:
    """Report key of a model folder: mean_pose, hmm, lstm, or bilstm_attn_<hidden> (the paper's rows)."""
    name = model_dir.name
    return "lstm" if name.startswith("lstm") else name


def label(key: str) -> str:
    """Row label in the Markdown table."""
    if key.startswith("bilstm_attn_"):
        return f"ours-{key.rsplit('_', 1)[1]}"
    return LABELS.get(key, key)


def predictor(model_dir: Path) -> Callable[[list[TakeArrays]], list[np.ndarray]]:
    """A function from takes to (frames, 51) predictions on the 0-1 scale, for any trained model folder."""
    if (model_dir / "mean_pose.npy").is_file():
        mean = np.load(model_dir / "mean_pose.npy", allow_pickle=False)
        return lambda takes: [np.tile(mean, (len(t.valid), 1)) for t in takes]
    if (model_dir / "hmm.npz").is_file():
        from .models.hmm import HMMBaseline

        model = HMMBaseline.load(model_dir / "hmm.npz")
        return lambda takes: [np.clip(model.predict(t.features[:, : model.n_audio]), 0, 1) for t in takes]
    from .infer import Animator

    a = Animator.load(model_dir / "best.pt")
    return lambda takes: [np.clip(p, 0, 1) for p in predict_takes(a.net, takes, a.mean, a.std)]


def scored_channels(subset: str) -> np.ndarray:
    """Lower-face sets are scored on lower-face channels only; the others on all."""
    ch = np.array([c.region == "lower" for c in C.channels()]) if subset.startswith("F") else np.ones(51, bool)
    return ch


def evaluate(shards: Path, models: Path) -> tuple[dict[str, Any], dict]:
    """RMSE per model and held-out set, and the predictions used for the plots."""
    results: dict[str, dict[str, float]] = {}
    per_channel: dict[str, dict[str, dict[str, float]]] = {}
    kept: dict = {}
    test = {s: load_takes(shards, [s], "test") for s in SETS}
    for actor, subsets in ACTORS.items():
        for model_dir in sorted(p for p in (models / actor).glob("*") if (p / "summary.json").is_file()):
            key = model_key(model_dir)
            predict = predictor(model_dir)
            for subset in subsets:
                takes = test[subset]
                if not takes:
                    continue  # sets with no test takes are left out, not zero
                preds = predict(takes)
                chans = scored_channels(subset)
                results.setdefault(key, {})[subset] = round(rmse(preds, takes, chans), 5)
                names = C.names()
                per_channel.setdefault(key, {})[subset] = {
                    names[j]: round(rmse(preds, takes, np.eye(51, dtype=bool)[j]), 5)
                    for j in range(51) if chans[j] and any(t.mask[:, j].any() for t in takes)}
                kept.setdefault(subset, {"take": takes[0], "preds": {}})["preds"][key] = preds[0]
    for key, row in results.items():
        row["mean"] = round(float(np.mean([row[s] for s in SETS if s in row])), 5)
    # takes of other subsets (e.g. a real capture added with add-take) are never trained on: score them all
    import json as _json

    manifest = _json.loads((shards / "_manifest.json").read_text())
    external: dict[str, dict[str, float]] = {}
    lower = np.array([c.region == "lower" for c in C.channels()])
    for subset in sorted(set(manifest["splits"]) - set(SETS)):
        takes = load_takes(shards, [subset])
        for actor in ACTORS:
            for model_dir in sorted(p for p in (models / actor).glob("*") if (p / "summary.json").is_file()):
                preds = predictor(model_dir)(takes)
                external.setdefault(subset, {})[f"{actor}/{model_key(model_dir)}"] = round(rmse(preds, takes, lower), 5)
    report = {"units": "0-1", "models": results, "per_channel": per_channel, "external": external,
              "paper_table1_reference": PAPER_TABLE1,
              "note": "RMSE over all valid frames of each set's held-out test takes, recorded channels only; F sets on lower-face channels."}
    return report, kept


def markdown(report: dict) -> str:
    """Table 1's shape: rows are models, columns Mean then the sets; best per column in bold."""
    models = report["models"]
    cols = ["mean"] + [s for s in SETS if any(s in r for r in models.values())]
    keys = [k for k in ROW_ORDER if k in models] + sorted(k for k in models if k not in ROW_ORDER)
    best = {c: min((models[k][c] for k in keys if c in models[k]), default=None) for c in cols}
    lines = ["# Held-out RMSE (0-1 scale)", "", "| Algorithm | " + " | ".join("Mean" if c == "mean" else c for c in cols) + " |",
             "|---" * (len(cols) + 1) + "|"]
    for k in keys:
        cells = []
        for c in cols:
            v = models[k].get(c)
            cells.append("-" if v is None else (f"**{v:.4f}**" if v == best[c] else f"{v:.4f}"))
        lines.append(f"| {label(k)} | " + " | ".join(cells) + " |")
    for subset, scores in (report.get("external") or {}).items():
        lines += ["", f"## {subset}: takes never trained on (e.g. a real capture), lower-face channels", "",
                  "| Model | RMSE |", "|---|---|"]
        lines += [f"| {k} | {v:.4f} |" for k, v in sorted(scores.items(), key=lambda kv: kv[1])]
    lines += ["", "F sets are scored on lower-face channels, M sets on the whole face; sets without test takes are left out.",
              "", "## The paper's Table 1 (their data; for reference, not comparable)", "",
              "| Algorithm | Mean | F1 | F2 | F3 | F4 | M1 | M2 |", "|---|---|---|---|---|---|---|---|"]
    for k, row in PAPER_TABLE1.items():
        lines.append(f"| {label(k)} | " + " | ".join(f"{row[c]:.4f}" for c in ("mean", *SETS)) + " |")
    return "\n".join(lines) + "\n"


def plots(report: dict, kept: dict, models: Path, out: Path) -> list[Path]:
    """rmse.png (grouped bars), per-set curve plots of one test take, and loss curves per trained network."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    res = report["models"]
    keys = [k for k in ROW_ORDER if k in res] + sorted(k for k in res if k not in ROW_ORDER)
    cols = [s for s in SETS if any(s in r for r in res.values())] + ["mean"]
    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / max(len(keys), 1)
    for i, k in enumerate(keys):
        xs = [j + i * width for j, c in enumerate(cols) if c in res[k]]
        ax.bar(xs, [res[k][c] for c in cols if c in res[k]], width, label=label(k))
    ax.set_xticks([j + 0.4 - width / 2 for j in range(len(cols))], ["Mean" if c == "mean" else c for c in cols])
    ax.set_ylabel("RMSE (0-1)")
    ax.set_title("Held-out RMSE per set")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "rmse.png", dpi=110)
    plt.close(fig)
    written.append(out / "rmse.png")
    names = C.names()
    for subset, info in kept.items():
        take: TakeArrays = info["take"]
        fig, axes = plt.subplots(len(PLOT_CHANNELS), 1, figsize=(10, 8), sharex=True)
        t = np.arange(len(take.valid)) / 30
        for ax, ch in zip(axes, PLOT_CHANNELS):
            j = names.index(ch)
            ax.set_ylabel(ch, fontsize=8)
            if not take.mask[:, j].any():
                ax.text(0.5, 0.5, f"{ch} not recorded in {subset}", transform=ax.transAxes, ha="center", fontsize=9)
                continue
            ax.plot(t, take.targets[:, j] / 100, color="black", lw=1.5, label="truth")
            for k, p in info["preds"].items():
                ax.plot(t, p[:, j], lw=0.9, label=label(k))
        axes[0].legend(fontsize=7, ncol=4)
        axes[0].set_title(f"{take.take}: predicted vs true")
        axes[-1].set_xlabel("s")
        fig.tight_layout()
        path = out / f"curves_{subset}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    (out / "curves").mkdir(exist_ok=True)
    from . import checkpoint as ckpt

    for best in sorted(models.glob("*/*/best.pt")):
        hist = ckpt.load(best)["history"]
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(range(1, len(hist["train"]) + 1), hist["train"], label="train loss")
        ax2 = ax.twinx()
        ax2.plot(range(1, len(hist["val"]) + 1), hist["val"], color="C1", label="validation RMSE")
        ax.set_xlabel("epoch")
        ax.set_title(f"{best.parent.parent.name}/{best.parent.name}")
        fig.legend(fontsize=8)
        fig.tight_layout()
        path = out / "curves" / f"{best.parent.parent.name}_{best.parent.name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def preview(kept: dict, report: dict, aligned: Path, out: Path, seconds: float = 20.0) -> Path | None:
    """A test take rendered twice, truth beside the best model's prediction, with its audio muxed."""
    import tempfile

    import imageio_ffmpeg

    from capture.sim.render import render_rgb
    from dataset.audio import read_mono, write_pcm16

    if not kept:
        return None
    subset = next(s for s in ("M1", "M2", "F1", "F2", "F3", "F4") if s in kept)
    info = kept[subset]
    res = report["models"]
    best = min((k for k in info["preds"] if subset in res.get(k, {})), key=lambda k: res[k][subset])
    take: TakeArrays = info["take"]
    n = min(len(take.valid), int(seconds * 30))
    audio, rate = read_mono(aligned / take.take / "audio.wav")
    path = out / "preview.mp4"
    head = np.zeros(6, np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "a.wav"
        write_pcm16(wav, audio[: n * 1470], rate)
        writer = imageio_ffmpeg.write_frames(str(path), (640, 240), fps=30, audio_path=str(wav), audio_codec="aac",
                                             macro_block_size=8, quality=7)
        writer.send(None)
        import cv2

        for k in range(n):
            truth = render_rgb(take.targets[k], head)
            pred = render_rgb(info["preds"][best][k] * 100, head)
            cv2.putText(truth, "truth", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
            cv2.putText(pred, label(best), (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
            writer.send(np.ascontiguousarray(np.concatenate([truth, pred], axis=1)[:, :, ::-1]))
        writer.close()
    return path


def run(params: dict, ctx) -> None:
    """Pipeline stage: write reports/rmse.{md,json,png}, curve plots, loss curves and preview.mp4."""
    models, shards, aligned = ctx.deps[0], ctx.deps[1], ctx.deps[2]
    out = ctx.outs[0]
    report, kept = evaluate(shards, models)
    (out / "rmse.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    (out / "rmse.md").write_text(markdown(report), encoding="utf-8")
    plots(report, kept, models, out)
    if (params.get("evaluate") or {}).get("preview", True):
        preview(kept, report, aligned, out)
    ctx.log.info("evaluated %d models", len(report["models"]))
