"""import + align + features + shard wall time per hour of session, at paper scale (2 h), as a real-time factor;
then one more take added, and the time to bring the shards up to date against that full build.

Usage: python bench/pipeline.py [--scale 1.0] [-j 2]
Scale 1.0 is the paper's take counts: 15 takes for each of F1-F4 and 30 for each of M1-M2 (audio and solver output
only: video does not enter these stages). The simulated takes last about 46 s, not a minute, so the session hours
and the real-time factor are computed from the takes' true durations (frames on the 30 FPS grid in their align
reports). Capture is run first and not timed.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAPER_MINUTES = {"F1": 15, "F2": 15, "F3": 15, "F4": 15, "M1": 30, "M2": 30}


def session_hours(ws: Path) -> float:
    """Hours of session in a workspace: frames on the 30 FPS grid in its align reports (the takes' true length)."""
    frames = sum(json.loads(p.read_text())["frames"] for p in (ws / "aligned").glob("*/*/align_report.json"))
    return frames / 30 / 3600


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("-j", "--jobs", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ws = Path(tmp) / "ws"
        a2f = [sys.executable, "-m", "dag.cli", "-C", str(ws)]
        subprocess.run([sys.executable, "-m", "dag.cli", "init", str(ws)], check=True, capture_output=True)
        takes = [f"{s}/sim-{i:03d}" for s, m in PAPER_MINUTES.items() for i in range(max(1, round(m * args.scale)))]
        sets = ["--set", f"capture.takes=[{', '.join(takes)}]", "--set", "capture.video=none"]
        t0 = time.perf_counter()
        subprocess.run([*a2f, "run", "capture", "-j", str(args.jobs), *sets], check=True, capture_output=True, cwd=REPO)
        capture_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        proc = subprocess.run([*a2f, "run", "shard", "-j", str(args.jobs), *sets], check=True, capture_output=True,
                              text=True, cwd=REPO)
        wall = time.perf_counter() - t0
        hours = session_hours(ws)  # the takes' true durations, not their count
        print(f"{len(takes)} takes ({hours:.2f} h of session, {hours * 3600 / len(takes):.0f} s a take), -j {args.jobs}")
        print("\n".join(line for line in proc.stderr.splitlines() if re.match(r"^(stage|import|align|qa|features|shard|total)\b", line)))
        print(f"capture (simulate + replay, not counted): {capture_s:.1f} s")
        print(f"import + align + features + shard: {wall:.1f} s = {wall / hours:.0f} s per hour of session, "
              f"{hours * 3600 / wall:.0f}x real time")
        more = ["--set", f"capture.takes=[{', '.join(takes + ['F1/sim-900'])}]", "--set", "capture.video=none"]
        subprocess.run([*a2f, "run", "capture", *more], check=True, capture_output=True, cwd=REPO)
        t0 = time.perf_counter()
        proc = subprocess.run([*a2f, "run", "shard", "-j", str(args.jobs), *more], check=True, capture_output=True,
                              text=True, cwd=REPO)
        inc = time.perf_counter() - t0
        shard_line = next((line for line in proc.stderr.splitlines() if line.startswith("shard ")), "")
        print(f"one take added to {len(takes)}: shards up to date in {inc:.1f} s ({inc / wall:.1%} of the full build; "
              f"shard stage: {shard_line.split()[6] if shard_line else '?'}), one file written plus the manifest")


if __name__ == "__main__":
    main()
