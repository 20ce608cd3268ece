"""The demo's checked output: Table 1's order on the mean column, ours < LSTM and HMM < mean pose.

Usage: python bench/check_demo.py reports/rmse.json
Prints every set, and exits 1 when the order fails on the mean column. Per set it need not hold: on
the simulated demo data ours wins most F sets and the LSTM the M sets by a hair (see README).
"""

from __future__ import annotations

import json
import sys


def main() -> int:
    report = json.loads(open(sys.argv[1]).read())
    models = report["models"]
    ours = sorted(k for k in models if k.startswith("bilstm_attn_"))
    if not ours or "lstm" not in models or "hmm" not in models or "mean_pose" not in models:
        print(f"check_demo: report lacks a model ({', '.join(models)})")
        return 1
    cols = [c for c in models[ours[0]] if c in models["lstm"]]
    for c in cols:
        row = {k: models[k].get(c) for k in (*ours, "lstm", "hmm", "mean_pose")}
        print(f"{c:>5}: " + "  ".join(f"{k}={v:.4f}" for k, v in row.items() if v is not None))
    best_ours = min(models[k]["mean"] for k in ours)
    base = models["mean_pose"]["mean"]
    learnt = best_ours < base and models["hmm"]["mean"] < base
    wins = [c for c in cols if c != "mean" and min(models[k][c] for k in ours if c in models[k]) < models["lstm"][c]]
    print(f"check_demo: ours {best_ours:.4f} and hmm {models['hmm']['mean']:.4f} < mean pose {base:.4f}: "
          f"{'holds' if learnt else 'does NOT hold'}")
    print(f"check_demo: ours < lstm on {len(wins)} of {len(cols) - 1} sets ({', '.join(wins) or 'none'}); "
          f"mean column {best_ours:.4f} vs {models['lstm']['mean']:.4f}: "
          f"{'holds' if best_ours < models['lstm']['mean'] else 'does not hold'}")
    return 0 if learnt and best_ours < models["lstm"]["mean"] else 1


if __name__ == "__main__":
    sys.exit(main())
