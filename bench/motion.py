"""Does the face move? The loss terms against cross-validation folds of real speech: RMSE gain and motion.

Usage: python bench/motion.py [--folds 4] [--epochs 10] [--dir DIR] [--variants NAME,NAME]
The five FACEGOOD takes (../shared/data/facegood-1114) go into a fresh workspace as bench/tune.py adds them; the
shard stage splits them, and only the non-test takes are used: each variant (a network and its loss weights:
velocity w_vel, spread w_spread) is trained on all folds but one and scored on the held-out fold, for a fixed
number of epochs (no early stopping: the held-out fold chooses nothing). Per variant: the mean gain below the
training takes' mean pose, and over the moving channels (truth std > 0.05) of the held-out predictions the median
std ratio, Pearson r and p99 ratio. Writes bench/results/motion.json and motion.png (gain against std ratio).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

VARIANTS = {  # name: (model kind, loss weights)
    "ours": ("bilstm_attn", {}),
    "ours + velocity 1": ("bilstm_attn", {"w_vel": 1.0}),
    "ours + velocity 2": ("bilstm_attn", {"w_vel": 2.0}),
    "ours + velocity 1 + spread 0.03": ("bilstm_attn", {"w_vel": 1.0, "w_spread": 0.03}),
    "ours + velocity 1 + spread 0.1": ("bilstm_attn", {"w_vel": 1.0, "w_spread": 0.1}),
    "lstm": ("lstm", {}),
    "lstm + velocity 1": ("lstm", {"w_vel": 1.0}),
}
MOVING_STD = 0.05


def pool(shards: Path):
    """The non-test takes of the bench's subset, in take order."""
    from dataset.shards.loader import load_takes, read_manifest

    manifest = read_manifest(shards)
    test = set(manifest["splits"]["ST1"].get("test") or []) if "splits" in manifest else set()
    takes = [t for t in load_takes(shards, subsets=["ST1"]) if t.take not in test and t.take.split("/")[-1] not in test]
    return takes, sorted(test)


def score(kind: str, weights: dict, takes: list, folds: list[list[str]], epochs: int) -> dict:
    """Cross-validated gain and motion medians of one variant."""
    import numpy as np
    import torch

    from training import checkpoint as ckpt, crossval, motion
    from training.models.nets import build
    from training.trainer import TrainConfig, predict_takes, rmse

    by = {t.take: t for t in takes}
    cfg = TrainConfig(model=kind, hidden=32, epochs=epochs, lr=1e-3, w2=0.0, patience=epochs, threads=1, window=16,
                      dropout=0.3, input_noise=0.3, active_std=0.005, output_init="mean", **weights)
    ratios, preds, held_all = [], [], []
    for fold in folds:
        held, rest = [by[t] for t in fold], [t for t in takes if t.take not in fold]
        with tempfile.TemporaryDirectory(prefix="a2f-motion-") as tmp:
            from training.trainer import train

            train(cfg, rest, held, Path(tmp), log=lambda _m: None, keep_last=True)
            saved = ckpt.load(Path(tmp) / "best.pt")
        net = build(kind, rest[0].features.shape[1], cfg.hidden, rest[0].targets.shape[1], cfg.dropout, cfg.window,
                    cfg.attention_std)
        net.load_state_dict(saved["model"])
        p = predict_takes(net, held, saved["feat_mean"], saved["feat_std"], window=cfg.window)
        ratios.append(rmse(p, held) / crossval.mean_pose_rmse(rest, held))
        preds += p
        held_all += held
    width = takes[0].targets.shape[1]
    per = {j: motion.channel_stats(preds, held_all, j) for j in range(width)}
    summary = motion.summary(per, {j: motion.truth_std(held_all, j) for j in range(width)}, MOVING_STD)
    del torch
    return {"model": kind, **weights, "gain": round(float(1 - np.mean(ratios)), 4),
            "fold_gains": [round(1 - r, 4) for r in ratios], **motion.rounded(summary)}


def plot(rows: dict, path: Path) -> None:
    """Gain below the mean pose against the median std ratio, one point per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dag.escape import plot_text

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, r in rows.items():
        ax.scatter(r["std_ratio"], 100 * r["gain"], color="tab:blue" if r["model"] == "bilstm_attn" else "tab:orange")
        ax.annotate(plot_text(name), (r["std_ratio"], 100 * r["gain"]), fontsize=7, xytext=(4, 3), textcoords="offset points")
    ax.set_xlabel("median std ratio over moving channels (1: moves as much as the actor)")
    ax.set_ylabel("cross-validated gain below the mean pose (%)")
    ax.set_title("FACEGOOD folds of non-test takes: RMSE against motion")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--dir", help="workspace parent (default: a temporary folder)")
    ap.add_argument("--variants", help=f"comma-separated subset of: {', '.join(VARIANTS)}")
    args = ap.parse_args()
    import tune as bench_tune

    from training.folds import take_folds

    if not (bench_tune.FG / "bs_name.npy").is_file():
        raise SystemExit(f"{bench_tune.FG}: the FACEGOOD takes are not there")
    chosen = [v.strip() for v in args.variants.split(",")] if args.variants else list(VARIANTS)
    unknown = [v for v in chosen if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"--variants: unknown {unknown[0]!r} (one of: {', '.join(VARIANTS)})")
    ws = Path(args.dir or tempfile.mkdtemp(prefix="a2f-motion-")) / "ws"
    bench_tune.workspace(ws)
    bench_tune.a2f(ws, "run", "shard", "-j", "2")
    takes, test = pool(ws / "shards")
    folds = take_folds([t.take for t in takes], args.folds)
    rows = {}
    for name in chosen:
        t0 = time.monotonic()
        kind, weights = VARIANTS[name]
        rows[name] = {**score(kind, weights, takes, folds, args.epochs), "seconds": round(time.monotonic() - t0)}
        r = rows[name]
        print(f"{name:>34}: {100 * r['gain']:5.1f} % below the mean pose, std ratio {r['std_ratio']:.2f}, "
              f"r {r['r']:.2f}, p99 ratio {r['p99_ratio']:.2f} ({r['seconds']} s)", flush=True)
    out = REPO / "bench" / "results"
    result = {"command": "python bench/motion.py" + (f" --folds {args.folds}" if args.folds != 4 else "")
              + (f" --epochs {args.epochs}" if args.epochs != 10 else "") + (f" --variants '{args.variants}'" if args.variants else ""),
              "folds": folds, "test_takes": test, "epochs": args.epochs, "moving_std": MOVING_STD, "variants": rows}
    (out / "motion.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    plot(rows, out / "motion.png")
    print("wrote bench/results/motion.json and motion.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
