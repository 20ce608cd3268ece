"""Synthetic performer speed: minutes of session generated per CPU minute (target >= 10x real time on 2 cores).

Usage: python bench/simulate.py [--minutes M]
Runs `a2f simulate` with 1 and 2 worker processes on the same takes, in one command, and prints both.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run(jobs: int, minutes: float, out: Path, video: str) -> tuple[float, float, float]:
    """Wall seconds, session minutes, and session-min per CPU-min for one simulate run."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "simulate", str(out), "--minutes", str(minutes),
                           "-j", str(jobs), "--video", video], cwd=REPO, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    m = re.search(r"([\d.]+) min of session.*\(([\d.]+) session-min per CPU-min\)", proc.stdout)
    return wall, float(m.group(1)), float(m.group(2))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=1.0, help="minutes per subset (6 subsets)")
    args = ap.parse_args()
    print("video  jobs  wall_s  session_min  x_real_time(wall)  session_min_per_cpu_min  MB_per_min")
    with tempfile.TemporaryDirectory() as tmp:
        for video in ("none", "rgbd"):
            rows = []
            for jobs in (1, 2):
                out = Path(tmp) / f"{video}-j{jobs}"
                wall, mins, per_cpu = run(jobs, args.minutes, out, video)
                size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
                rows.append((jobs, wall, mins, per_cpu, size / 1e6 / mins))
                print(f"{video:>5}  {jobs:>4}  {wall:6.1f}  {mins:11.1f}  {mins * 60 / wall:17.1f}  {per_cpu:23.1f}  {size / 1e6 / mins:10.1f}")
            print(f"  {video}: 2 workers vs 1: {rows[0][1] / rows[1][1]:.2f}x; paper scale (2 h) on 2 workers: "
                  f"about {120 * rows[1][1] / rows[1][2]:.0f} s")


if __name__ == "__main__":
    main()
