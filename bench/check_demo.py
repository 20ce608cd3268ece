"""The demo's checked output: Table 1's order ours < LSTM < HMM < mean pose on the mean column (report's table1 summary).

Usage: python bench/check_demo.py reports/rmse.json
Prints every set of the simulated table and of the real-speech table (when the demo had real takes),
and exits 1 when the order fails on a mean column. Per set it need not hold: on the simulated demo data
ours wins most F sets and the LSTM the M sets by a hair (see README).
"""

from __future__ import annotations

import json
import sys


def check(name: str, models: dict) -> bool:
    """Print a table's sets and say whether ours < LSTM < HMM < mean pose holds on its mean column."""
    ours = sorted(k for k in models if k.startswith("bilstm_attn_"))
    if not ours or "lstm" not in models or "hmm" not in models or "mean_pose" not in models:
        print(f"check_demo: {name}: report lacks a model ({', '.join(models)})")
        return False
    cols = [c for c in models[ours[0]] if c in models["lstm"]]
    for c in cols:
        row = {k: models[k].get(c) for k in (*ours, "lstm", "hmm", "mean_pose")}
        row = {(models["lstm"].get("model", "lstm") if k == "lstm" else k): v for k, v in row.items()}
        print(f"{name} {c:>5}: " + "  ".join(f"{k}={v:.4f}" for k, v in row.items() if v is not None))
    best = min(models[k]["mean"] for k in ours)
    chain = [best, models["lstm"]["mean"], models["hmm"]["mean"], models["mean_pose"]["mean"]]
    holds = all(a < b for a, b in zip(chain, chain[1:]))
    wins = [c for c in cols if c != "mean" and min(models[k][c] for k in ours if c in models[k]) < models["lstm"][c]]
    print(f"check_demo: {name}: ours {chain[0]:.4f} < lstm {chain[1]:.4f} < hmm {chain[2]:.4f} < mean pose {chain[3]:.4f}: "
          f"{'holds' if holds else 'does NOT hold'}; ours {100 * (1 - chain[0] / chain[3]):.1f} % below the mean pose; "
          f"ours < lstm on {len(wins)} of {len(cols) - 1} sets ({', '.join(wins) or 'none'})")
    return holds


def main() -> int:
    report = json.loads(open(sys.argv[1]).read())
    ok = check("simulated", report["table1"]) if report["models"] or not report.get("real") else True
    if report.get("real"):
        ok = check("real", report["table1_real"]) and ok
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
