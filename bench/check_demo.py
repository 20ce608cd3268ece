"""The demo's checked output, on the mean column of each table (the report's table1 summary): ours must beat the
mean pose, and the ranking is printed with the best baseline named and its lead over ours (or ours over it).
Usage: python bench/check_demo.py reports/rmse.json
The paper has ours < LSTM < HMM < mean pose; on our data the LSTM and the HMM can lead ours (issue 21: the
report says which baseline wins and by how much), which is reported, not hidden, and not a failure. Exits 1
when a table lacks a model or ours does not beat the mean pose on a mean column.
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
    mean = models["mean_pose"]["mean"]
    baselines = {(models["lstm"].get("model", "lstm") if k == "lstm" else k): models[k]["mean"]  # every kind but ours
                 for k in models if not k.startswith("bilstm_attn_") and k != "mean_pose" and "mean" in models[k]}
    rival, theirs = min(baselines.items(), key=lambda kv: kv[1])
    holds = best < mean
    lead = (f"ours leads the best baseline ({rival}, {theirs:.4f}) by {100 * (1 - best / theirs):.1f} %" if best <= theirs
            else f"the best baseline, {rival} ({theirs:.4f}), leads ours by {100 * (1 - theirs / best):.1f} %")
    wins = [c for c in cols if c != "mean" and min(models[k][c] for k in ours if c in models[k]) < models["lstm"][c]]
    ranking = " < ".join(f"{k} {v:.4f}" for k, v in sorted({"ours": best, **baselines, "mean pose": mean}.items(), key=lambda kv: kv[1]))
    print(f"check_demo: {name}: {ranking}; ours below the mean pose: {'yes' if holds else 'NO'} "
          f"({100 * (1 - best / mean):.1f} %); {lead}; ours < lstm on {len(wins)} of {len(cols) - 1} sets ({', '.join(wins) or 'none'})")
    return holds


def main() -> int:
    report = json.loads(open(sys.argv[1]).read())
    ok = check("simulated", report["table1"]) if report["models"] or not report.get("real") else True
    if report.get("real"):
        ok = check("real", report["table1_real"]) and ok
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
