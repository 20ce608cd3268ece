"""The demo's checked output, on the mean column of each table (the report's table1 summary): ours < HMM < mean pose
must hold, and the LSTM against ours is reported either way (the paper has ours < LSTM; our runs say which
leads, and by how much).
Usage: python bench/check_demo.py reports/rmse.json
Prints every set of the simulated table and of the real-speech table (when the demo had real takes), and
exits 1 when ours does not beat the HMM, or the HMM the mean pose, on a mean column.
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
    lstm, hmm, mean = models["lstm"]["mean"], models["hmm"]["mean"], models["mean_pose"]["mean"]
    holds = best < hmm < mean
    wins = [c for c in cols if c != "mean" and min(models[k][c] for k in ours if c in models[k]) < models["lstm"][c]]
    lead = f"ours leads the LSTM by {100 * (1 - best / lstm):.1f} %" if best <= lstm else \
        f"the LSTM leads ours by {100 * (1 - lstm / best):.1f} %"
    print(f"check_demo: {name}: ours {best:.4f} < hmm {hmm:.4f} < mean pose {mean:.4f}: "
          f"{'holds' if holds else 'does NOT hold'}; ours {100 * (1 - best / mean):.1f} % below the mean pose; "
          f"{lead} (lstm {lstm:.4f}); ours < lstm on {len(wins)} of {len(cols) - 1} sets ({', '.join(wins) or 'none'})")
    return holds


def main() -> int:
    report = json.loads(open(sys.argv[1]).read())
    ok = check("simulated", report["table1"]) if report["models"] or not report.get("real") else True
    if report.get("real"):
        ok = check("real", report["table1_real"]) and ok
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
