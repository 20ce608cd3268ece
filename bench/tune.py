"""What tuning buys on real speech, and what it costs: the FACEGOOD takes as a new team would add them.

Usage: python bench/tune.py [--trials 8] [--folds 4] [--dir DIR] [--set KEY=VALUE ...]
The five FACEGOOD takes (../shared/data/facegood-1114) go into a fresh workspace under a new rig name,
subset and actor, with no per-actor settings: what a studio gets out of the box. `a2f run` then tunes the
actor (tune.trials trials, cross-validated over its non-test takes), trains every model of the profile and
scores the held-out take that no choice was made on. Writes bench/results/tune.json and tune.png: the best
cross-validated gain below the mean pose after each trial, against trials and against CPU minutes (wall
time of the single-threaded trials, read from the stage's log), and the held-out table.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FG = REPO.parent / "shared" / "data" / "facegood-1114"
ACTOR, SUBSET, RIG = "NEW", "ST1", "studio116"
MOUTH = "mouth_suck_dl,mouth_lowerLipDepress_l,mouth_lowerLipDepress_r"


def a2f(ws: Path, *args: str, timeout: float = 7200) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), *args], capture_output=True, text=True,
                          env=env, timeout=timeout)
    if proc.returncode != 0:
        raise SystemExit(f"a2f {' '.join(args)} failed: {proc.stderr.strip()[-600:]}")
    return proc


def workspace(ws: Path) -> None:
    """A fresh workspace holding the five takes as a new team adds them (no settings of theirs)."""
    a2f(ws.parent, "init", str(ws), "--no-simulator")
    for n in range(1, 6):
        a2f(ws, "add-take", "--solver", str(FG / "bs_value" / f"bs_value_1114_2_0{n}.npy"), "--channel-names",
            str(FG / "bs_name.npy"), "--rig", RIG, "--mouth", MOUTH, "--fps", "30", "--audio",
            str(FG / "wav" / f"1114_2_0{n}.wav"), "--subset", SUBSET, "--actor", ACTOR, "--take", f"take{n}")


def trial_times(log: Path) -> list[float]:
    """Seconds from the search's start to the end of each trial, from the stage's log lines."""
    stamps, start = [], None
    for line in log.read_text(encoding="utf-8").splitlines():
        when = datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f") if re.match(r"^\d{4}-", line) else None
        if when and " trial(s) of " in line:
            start = when
        elif when and start and re.search(r" trial \d+: (pruned|-?[\d.]+ % below)", line):
            stamps.append((when - start).total_seconds())
    return stamps


def curve(ws: Path) -> list[dict]:
    """Per trial: its state and gain, the best gain so far, and the minutes spent so far."""
    rows = list(csv.DictReader((ws / "tuned" / ACTOR / "trials.csv").open(encoding="utf-8")))
    times = trial_times(ws / "logs" / f"tune@{ACTOR}.log")
    best, out = None, []
    for row, t in zip(rows, times):
        gain = float(row["gain_mean"]) if row["gain_mean"] else None
        best = gain if best is None or (gain is not None and gain > best) else best
        out.append({"trial": int(row["trial"]), "state": row["state"], "gain": gain, "best": best, "minutes": round(t / 60, 2)})
    return out


def plot(points: list[dict], path: Path) -> None:
    """Best cross-validated gain against trials and against minutes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, key, label in ((axes[0], "trial", "trials"), (axes[1], "minutes", "CPU minutes (1 thread)")):
        ax.step([p[key] + (1 if key == "trial" else 0) for p in points], [100 * (p["best"] or 0) for p in points], where="post")
        ax.scatter([p[key] + (1 if key == "trial" else 0) for p in points if p["gain"] is not None],
                   [100 * p["gain"] for p in points if p["gain"] is not None], s=12, color="grey")
        ax.set_xlabel(label)
        ax.set_ylabel("cross-validated gain below the mean pose (%)")
    fig.suptitle("tune: FACEGOOD takes as a new team adds them (best so far; grey: each trial)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--dir", help="workspace parent (default: a temporary folder)")
    ap.add_argument("--set", action="append", default=[], help="more params overrides, as a2f run --set")
    args = ap.parse_args()
    if not (FG / "bs_name.npy").is_file():
        raise SystemExit(f"{FG}: the FACEGOOD takes are not there")
    parent = Path(args.dir or tempfile.mkdtemp(prefix="a2f-tune-"))
    ws = parent / "ws"
    workspace(ws)
    sets = [f"train.profiles.demo.tune.trials={args.trials}", f"train.profiles.demo.tune.folds={args.folds}", *args.set]
    t0 = time.monotonic()
    a2f(ws, "run", "-j", "2", *[x for s in sets for x in ("--set", s)])
    wall = time.monotonic() - t0
    report = json.loads((ws / "reports" / "rmse.json").read_text(encoding="utf-8"))
    real = report["real"]
    base = real["mean_pose"][SUBSET]
    points = curve(ws)
    best = json.loads((ws / "tuned" / ACTOR / "best.json").read_text(encoding="utf-8"))
    result = {"command": f"python bench/tune.py --trials {args.trials} --folds {args.folds}" + "".join(f" --set {s}" for s in args.set),
              "pipeline_wall_s": round(wall, 1), "trials": points, "chosen": best["settings"], "cv": best["cv"],
              "default_cv": best["default_cv"], "folds": best["folds"],
              "held_out": {m: {"rmse": r[SUBSET], "gain": round(1 - r[SUBSET] / base, 4)} for m, r in real.items()},
              "motion": {m: s.get(SUBSET) for m, s in (report.get("motion_summary") or {}).items()},
              "test_takes": report["splits"][SUBSET].get("test")}
    out = REPO / "bench" / "results"
    (out / "tune.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    plot(points, out / "tune.png")
    for m, r in sorted(result["held_out"].items(), key=lambda kv: kv[1]["rmse"]):
        print(f"{m:>16}: held-out RMSE {r['rmse']:.4f}, {100 * r['gain']:+.1f} % below the mean pose")
    print(f"cross-validated: chosen {100 * best['cv']['gain_mean']:.1f} %, defaults "
          f"{100 * best['default_cv']['gain_mean']:.1f} %; pipeline {wall / 60:.1f} min; wrote bench/results/tune.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
