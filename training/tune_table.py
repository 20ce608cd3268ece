"""The tune stage's trials table (trials.csv): one row per trial, its settings and its fold scores."""

from __future__ import annotations

from dag.escape import csv_line


def trials_csv(results: list[dict], names: list[str]) -> str:
    """CSV text: number, state, each searched setting, each fold's gain below the mean pose, mean, epochs trained.

    Work is counted in epochs and frames, which the same inputs reproduce; wall time goes to the log.
    """
    folds = max((len(r["cv"]["folds"]) for r in results if r.get("cv")), default=0)
    lines = [csv_line(["trial", "state", *names, *[f"fold_{i + 1}_gain" for i in range(folds)], "gain_mean", "gain_std",
                "epochs_trained", "frames_per_epoch"])]
    for r in results:
        cv = r.get("cv") or {}
        scores = cv.get("folds") or []
        gains = [f"{1 - s['ratio']:.6f}" for s in scores] + [""] * (folds - len(scores))
        lines.append(csv_line([r["number"], r["state"], *[r["params"].get(n, "") for n in names], *gains,
                    f"{cv['gain_mean']:.6f}" if cv else "", f"{cv['ratio_std']:.6f}" if cv else "",
                    sum(s["epochs"] for s in scores), scores[0]["frames"] if scores else ""]))
    return "".join(lines)
