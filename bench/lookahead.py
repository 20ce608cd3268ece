"""What a short lookahead buys and costs: end-to-end streaming latency against accuracy on real speech, per window
future (the training profile's window_future) and MFCC deltas.

Usage: python bench/lookahead.py [--seconds 32] [--folds 2] [--epochs 3] [--settings 'NAME;NAME'] [--dir DIR]
                                 [--out bench/results/lookahead.json]

Per setting (64-frame windows with `future` frames after the frame; the features' deltas and Savitzky-Golay width):
(a) the stream: an attention BiLSTM of hidden 32 of that shape (untrained weights: the timing does not depend on them)
    streams eSpeak speech played in real time in 10 ms chunks along `a2f infer --stream --livelink-udp`'s own path
    (Streamer, pacer, sender; one torch thread, the margin measured on a throwaway stream) to a receiver thread on
    127.0.0.1 decoding every packet. End to end: from the moment a row's own audio sample played (row m: sample
    735 m) to its packet's arrival at the receiver, median and p99; packets a second and the jitter of their arrival
    intervals from the second second on (a take's first frames wait for the deltas' fit over its first frames, as
    offline's, so with a lead shorter than that fit they leave late: first_second_late_max_ms); the lead the stream
    planned (window future, deltas' reach, analysis window, odd row, chunk, margin).
(b) the accuracy: cross-validation by take of the FACEGOOD takes' non-test takes (../shared/data/facegood-1114 in a
    fresh workspace, split by the shard stage, folds as bench/motion.py), the demo profile's bilstm_attn_32 settings
    (velocity term 1, dropout and input noise 0.3) at window 64 with that future, a fixed number of epochs and the same
    seed for every setting; the gain below the training takes' mean pose on the held-out takes. No deltas: the
    shards' first 13 columns (what `features: {deltas: 0}` computes); deltas over 3 frames: recomputed from those.
Writes bench/results/lookahead.json and lookahead.png. Run it on a quiet machine: the latency is real time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from capture.rigs import builtin  # noqa: E402
from dataset.features.mfcc import FeatureParams, with_deltas  # noqa: E402
from dataset.rates import SAMPLE_RATE  # noqa: E402
from training import livelink_stream as L  # noqa: E402
from training.infer import Animator  # noqa: E402
from training.models.nets import build  # noqa: E402

SETTINGS = {  # name: (window future (None: centred, the paper's), deltas, delta width)
    "centred (31), deltas 2 x 9": (None, 2, 9),
    "future 8, deltas 2 x 9": (8, 2, 9),
    "future 2, deltas 2 x 9": (2, 2, 9),
    "future 0, deltas 2 x 9": (0, 2, 9),
    "future 0, deltas 2 x 3": (0, 2, 3),
    "future 0, no deltas": (0, 0, 9),
}
WINDOW, HIDDEN = 64, 32


def animator(future: int | None, params: FeatureParams) -> Animator:
    """An untrained attention BiLSTM of HIDDEN on ARKit's 52 reading 64-frame windows with `future`."""
    torch.manual_seed(0)
    rig = builtin("arkit52")
    net = build("bilstm_attn", params.dim, HIDDEN, rig.width, 0.0, WINDOW, future=future).eval()
    return Animator(net, torch.zeros(params.dim), torch.ones(params.dim), params, "bilstm_attn", rig, future=future)


def stream(future: int | None, params: FeatureParams, audio: np.ndarray) -> dict:
    """Stream `audio` in real time; the end-to-end latency at the receiver, the rate and the jitter."""
    from livelink_stream import play

    run = play(animator(future, params), audio)
    log, rx, source, s, margin, lead = run.log, run.rx, run.source, run.streamer, run.margin, run.lead
    f = L.figures(log)
    arrived, frames = np.asarray(rx.arrived), np.asarray(rx.frames)
    e2e = 1000 * (arrived - (source.t0 + frames / L.FPS))  # a row's own sample played -> its packet received
    steady = arrived[L.FPS:]  # from the second second on: a take's first frames wait for the deltas' fit over its
    gaps = np.diff(steady)  # first delta_width frames (offline's rule at a take's ends), late when the lead is short
    late = 1000 * (np.asarray(log.sent) - np.asarray(log.due))
    return {"frames_sent": f.frames, "frames_received": len(frames), "received_in_order": rx.frames == log.rows,
            "duration_s": round(float(arrived[-1] - arrived[0]), 3),
            "fps": round((len(steady) - 1) / float(steady[-1] - steady[0]), 3), "jitter_ms": round(1000 * float(gaps.std()), 3),
            "first_second_late_max_ms": round(float(late[:L.FPS].max()), 1),
            "late_rows": int(np.sum(late > 1.0)), "late_max_ms": round(float(late.max()), 1),
            "end_to_end_median_ms": round(float(np.median(e2e)), 1), "end_to_end_p99_ms": round(float(np.percentile(e2e, 99)), 1),
            "end_to_end_max_ms": round(float(e2e.max()), 1), "lead_ms": round(1000 * lead, 1),
            "margin_ms": round(1000 * margin, 1), "lookahead_frames": s.lookahead_frames,
            "processing_median_ms": round(f.latency_median_ms, 1), "processing_p99_ms": round(f.latency_p99_ms, 1),
            "send_errors": f.errors}


def featured(takes: list, deltas: int, width: int) -> list:
    """The takes' features with `deltas` over `width` frames: the shards' coefficients (their first 13 columns), the
    deltas recomputed unless they are the shards' own."""
    p = FeatureParams(deltas=deltas, delta_width=width)
    if (deltas, width) == (2, 9):
        return takes
    out = []
    for t in takes:
        feats = with_deltas(t.features[:, :p.n_mfcc].astype(np.float64), p).astype(np.float32)
        out.append(replace(t, features=feats, padded=None))
    return out


def accuracy(future: int | None, deltas: int, width: int, takes: list, folds: list, epochs: int) -> dict:
    """Cross-validated gain below the mean pose of the demo profile's bilstm_attn_32 at window 64 with `future`."""
    from training.crossval import cross_validate
    from training.trainer import TrainConfig

    cfg = TrainConfig(model="bilstm_attn", hidden=HIDDEN, epochs=epochs, lr=1e-3, w2=0.0, w_vel=1.0, patience=epochs,
                      threads=1, window=WINDOW, window_future=future, dropout=0.3, input_noise=0.3, active_std=0.005,
                      output_init="mean", seed=0)
    cv = cross_validate(cfg, featured(takes, deltas, width), folds)
    return {"gain": round(cv["gain_mean"], 4), "fold_gains": [round(1 - f["ratio"], 4) for f in cv["folds"]],
            "rmse": [f["rmse"] for f in cv["folds"]], "mean_pose_rmse": [f["mean_pose_rmse"] for f in cv["folds"]]}


def plot(rows: dict, path: Path) -> None:
    """Cross-validated gain below the mean pose against the end-to-end p99, one point per setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dag.escape import plot_text

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for i, (name, r) in enumerate(rows.items()):  # labels alternate above and below: neighbours lie close
        ax.scatter(r["stream"]["end_to_end_p99_ms"], 100 * r["accuracy"]["gain"], color="tab:blue")
        ax.annotate(plot_text(name), (r["stream"]["end_to_end_p99_ms"], 100 * r["accuracy"]["gain"]), fontsize=7,
                    xytext=(4, 4 if i % 2 == 0 else -11), textcoords="offset points")
    ax.margins(x=0.25, y=0.15)  # room for the labels at the edges
    ax.axvline(100, color="grey", lw=0.8, ls="--", label="the issue's goal: p99 under 100 ms")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("end-to-end latency p99 (ms, audio sample played to packet received)")
    ax.set_ylabel("cross-validated gain below the mean pose (%)")
    ax.set_title("Window future against latency: FACEGOOD folds, hidden 32, 2 cores")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def real_speech(workdir: Path | None, folds_k: int) -> tuple[list, list, list]:
    """The FACEGOOD takes in a fresh workspace (or the one under `workdir`): the non-test takes, folds, test takes."""
    import motion
    import tune as bench_tune

    from training.folds import take_folds

    if not (bench_tune.FG / "bs_name.npy").is_file():
        raise SystemExit(f"{bench_tune.FG}: the FACEGOOD takes are not there")
    ws = Path(workdir or tempfile.mkdtemp(prefix="a2f-lookahead-")) / "ws"
    if not (ws / "shards" / "_manifest.json").is_file():
        bench_tune.workspace(ws)
        bench_tune.a2f(ws, "run", "shard", "-j", "2")
    takes, test = motion.pool(ws / "shards")
    return takes, take_folds([t.take for t in takes], folds_k), test


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=32.0, help="speech streamed in real time per setting")
    ap.add_argument("--folds", type=int, default=2)
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--settings", help=f"comma-separated subset of: {'; '.join(SETTINGS)} (separate with ;)")
    ap.add_argument("--dir", help="workspace parent (default: a temporary folder; an existing one is reused)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "lookahead.json",
                    help="the results (the plot beside it, .png)")
    args = ap.parse_args()
    from livelink_stream import speech

    chosen = [v.strip() for v in args.settings.split(";")] if args.settings else list(SETTINGS)
    unknown = [v for v in chosen if v not in SETTINGS]
    if unknown:
        raise SystemExit(f"--settings: unknown {unknown[0]!r} (one of: {'; '.join(SETTINGS)})")
    t_start = time.monotonic()
    takes, folds, test = real_speech(Path(args.dir) if args.dir else None, args.folds)
    audio = speech(args.seconds)
    rows = {}
    for name in chosen:
        future, deltas, width = SETTINGS[name]
        params = FeatureParams(deltas=deltas, delta_width=width)
        load = os.getloadavg()[0]
        t0 = time.monotonic()
        r = {"window_future": 31 if future is None else future, "deltas": deltas, "delta_width": width,
             "stream": stream(future, params, audio) | {"load_avg_1min_before": round(load, 2)}}
        r["accuracy"] = accuracy(future, deltas, width, takes, folds, args.epochs)
        r["seconds"] = round(time.monotonic() - t0)
        rows[name] = r
        st, acc = r["stream"], r["accuracy"]
        print(f"{name:>28}: end to end median {st['end_to_end_median_ms']:7.1f} ms, p99 {st['end_to_end_p99_ms']:7.1f} ms "
              f"(lead {st['lead_ms']:.0f} ms), {st['fps']:.2f} FPS, jitter {st['jitter_ms']:.2f} ms; "
              f"{100 * acc['gain']:5.1f} % below the mean pose ({r['seconds']} s)", flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=REPO).stdout.strip()
    command = "python bench/lookahead.py" + "".join(f" --{k} {v}" for k, v, d in (
        ("seconds", args.seconds, 32.0), ("folds", args.folds, 2), ("epochs", args.epochs, 3)) if v != d)
    default_out = args.out.resolve() == (REPO / "bench" / "results" / "lookahead.json").resolve()
    command += "" if default_out else f" --out {args.out}"
    doc = {"command": command + (f" --settings '{args.settings}'" if args.settings else ""), "commit": commit,
           "cpus": os.cpu_count(), "torch": torch.__version__, "window": WINDOW, "hidden": HIDDEN,
           "audio_s": round(len(audio) / SAMPLE_RATE, 3), "chunk_ms": L.CHUNK_MS, "folds": folds, "test_takes": test,
           "epochs": args.epochs, "wall_s": round(time.monotonic() - t_start), "settings": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    plot(rows, args.out.with_suffix(".png"))
    print(f"wrote {args.out} and {args.out.with_suffix('.png').name} in {doc['wall_s'] / 60:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
