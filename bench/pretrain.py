"""Does pretraining on synthetic speech help real speech? The demo's network pretrained on the pretrain stage's
corpus, then trained on cross-validation folds of real speech.

Usage: python bench/pretrain.py [--folds 4] [--epochs 10] [--minutes 30] [--pretrain-epochs 20] [--language mix] [--seed 0]
    [--dir DIR]
The corpus is the one the pretrain stage makes (training.pretrain.corpus, capture/sim/corpus.py): eSpeak NG speech
in the languages of capture/data/corpus.yaml (en: the simulator's performers reading its English grammar; cmn:
random sentences of common Mandarin words in eSpeak's Mandarin voices; mix: the two take by take) with the
simulator's coarticulated lower-face curves as targets (Faceshift's 51), its audio through an 8 kHz band (a 16 kHz
recording such as FACEGOOD's, so the mel bands above it are empty as in the real takes) and the shard stage's MFCCs.
The demo profile's network and loss (ours-32 + velocity 1, bench/motion.py's "ours + velocity 1") trains on it for
--pretrain-epochs epochs. Then, on the FACEGOOD folds of bench/motion.py, each fold's network starts from the
pretrained one (every weight but the last layer, whose 116 channels are FACEGOOD's rig: training.trainer.train's
`start`) and trains as bench/motion.py's variants do. Scores as bench/motion.py. The baseline (random start) runs in
the same command on the same folds. Writes
bench/results/pretrain_<language>[_<minutes>min][_<epochs>epochs][_seed<seed>].json.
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


def pretrain(minutes: float, epochs: int, out: Path, language: str, seed: int = 0) -> tuple[Path, dict]:
    """The demo's network trained on `minutes` of the corpus (training.pretrain.corpus, as the pretrain stage makes
    it: 8 kHz band, default features); its checkpoint and what it cost."""
    from motion import DEMO
    from dataset.features.mfcc import FeatureParams
    from training.pretrain import DEFAULTS, corpus
    from training.trainer import TrainConfig, train

    t0 = time.monotonic()
    takes = corpus({**DEFAULTS, "minutes": minutes, "language": language, "seed": seed}, FeatureParams())
    made = time.monotonic() - t0
    print(f"{len(takes)} synthetic takes ({sum(len(t.valid) for t in takes) / 1800:.1f} min) in {made:.0f} s", flush=True)
    cfg = TrainConfig(**{**DEMO, "w_vel": 1.0, "epochs": epochs, "patience": epochs, "seed": seed})
    summary = train(cfg, takes[1:], takes[:1], out, log=lambda m: print("  pretrain " + m, flush=True))
    return out / "best.pt", {"takes": len(takes), "minutes": round(sum(len(t.valid) for t in takes) / 1800, 1),
                             "make_s": round(made), "train_s": round(time.monotonic() - t0 - made),
                             "val_rmse": round(float(summary["best_val"]), 4)}


def main() -> int:
    import motion as bench_motion
    import tune as bench_tune

    from training.folds import take_folds

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--pretrain-epochs", type=int, default=20)
    ap.add_argument("--language", choices=("en", "cmn", "mix"), default="mix", help="the corpus's language")
    ap.add_argument("--seed", type=int, default=0, help="of the corpus, the pretraining and the folds' networks")
    ap.add_argument("--dir", help="workspace parent (default: a temporary folder)")
    args = ap.parse_args()
    if not (bench_tune.FG / "bs_name.npy").is_file():
        raise SystemExit(f"{bench_tune.FG}: the FACEGOOD takes are not there")
    root = Path(args.dir or tempfile.mkdtemp(prefix="a2f-pretrain-"))
    checkpoint, made = pretrain(args.minutes, args.pretrain_epochs, root / "pretrained", args.language, args.seed)
    ws = root / "ws"
    bench_tune.workspace(ws)
    bench_tune.a2f(ws, "run", "shard", "-j", "2")
    takes, test = bench_motion.pool(ws / "shards")
    lower = bench_motion.mouth(ws / "shards")
    folds = take_folds([t.take for t in takes], args.folds)
    rows = {}
    for name, start in (("ours + velocity 1 (random start)", None), ("ours + velocity 1 (pretrained start)", checkpoint)):
        t0 = time.monotonic()
        preds = bench_motion.out_of_fold("bilstm_attn", {"w_vel": 1.0, "seed": args.seed}, takes, folds, args.epochs, start)[1]
        rows[name] = {**bench_motion.score(preds, takes, folds, lower), "seconds": round(time.monotonic() - t0)}
        r = rows[name]
        print(f"{name}: {100 * r['gain']:.1f} % below the mean pose, std ratio {r['std_ratio']:.2f}, r {r['r']:.2f}",
              flush=True)
    result = {"folds": folds, "test_takes": test, "epochs": args.epochs, "pretraining": {**made, "epochs": args.pretrain_epochs, "language": args.language},
              "command": "python bench/pretrain.py" + (f" --minutes {args.minutes:g}" if args.minutes != 30 else "")
              + (f" --pretrain-epochs {args.pretrain_epochs}" if args.pretrain_epochs != 20 else "")
              + (f" --language {args.language}" if args.language != "mix" else "") + (f" --seed {args.seed}" if args.seed else ""),
              "commit": bench_motion.commit(), "variants": rows}
    stem = (f"pretrain_{args.language}" + (f"_{args.minutes:g}min" if args.minutes != 30 else "")
            + (f"_{args.pretrain_epochs}epochs" if args.pretrain_epochs != 20 else "") + (f"_seed{args.seed}" if args.seed else ""))
    out = REPO / "bench" / "results" / f"{stem}.json"
    out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
