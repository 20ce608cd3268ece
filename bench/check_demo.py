"""The demo's checked output: every model must beat the mean pose, and ours is compared with the LSTM.

Usage: python bench/check_demo.py reports/rmse.json
Exits 1 if the HMM or the attention BiLSTM does not beat the mean pose on the mean column (then it has
learnt nothing). Table 1's ours < LSTM is printed per set, holding or not: on the simulated demo data it
holds for most F sets and not for the M sets (see README), a fact to report, not to hide.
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
    return 0 if learnt else 1


if __name__ == "__main__":
    sys.exit(main())
