"""Cost curves at archive scale: the ingest stages (import, align, qa, features, shard) on 0.5, 1, 2 and 4 hours of
simulated session, and the loader as the loaded hours grow.

Usage: python bench/scale.py [--hours 0.5,1,2,4] [-j 2] [--out bench/results/scale.json]
                             [--plot bench/results/scale.png]

For each size, in a fresh workspace: takes spread over the paper's six subsets in its proportions (F1-F4 15 min,
M1-M2 30 min each), simulated and captured with `capture.video=none` (not timed; video does not enter these
stages), then `a2f run shard -j J`. Per stage, from the run's own timing table: seconds, seconds per hour of session,
the real-time factor (session hours from the takes' true durations: frames on the 30 FPS grid in their align
reports) and the peak resident memory of its largest item. Then, per size, training's loader in fresh processes:
the take cache filled from the shards, then loaded from it (`load_takes(cache=...)`) and one epoch of
`ContiguousRuns` drawn: windows/s and resident memory (anonymous: what the process itself holds; file-backed: mapped
cache pages, shared between processes and reclaimable).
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
sys.path.insert(0, str(Path(__file__).resolve().parent))

from pipeline import PAPER_MINUTES, session_hours  # noqa: E402  (the paper's subsets; hours from align reports)

INGEST = ("import", "align", "qa", "features", "shard")
TAKE_S = 46.0  # a simulated take's mean length, to choose how many takes make the hours asked for
LOADER = r"""
import json, sys, time
from pathlib import Path
import torch
from dataset.shards.loader import ContiguousRuns, load_takes
def mem():
    out = {}
    for line in open("/proc/self/status"):
        k, _, v = line.partition(":")
        if k in ("VmHWM", "VmRSS", "RssAnon", "RssFile"):
            out[k] = int(v.split()[0]) / 1024
    return out
torch.set_num_threads(1)
start = mem()
t0 = time.perf_counter()
takes = load_takes(Path(sys.argv[1]), cache=Path(sys.argv[2]))
load_s = time.perf_counter() - t0
after_load = mem()
runs = ContiguousRuns(takes, run_length=32)  # what training draws: shuffled runs of 32 frames, batches of 4 runs
loader = torch.utils.data.DataLoader(runs, batch_size=4, num_workers=0)
n, t0 = 0, time.perf_counter()
for xb, yb, mb, vb in loader:
    n += xb.shape[0] * xb.shape[1]
rate = n / (time.perf_counter() - t0)
print(json.dumps({"windows": n, "load_s": load_s, "windows_per_s": rate, "start": start, "after_load": after_load,
                  "end": mem()}))
"""


def _takes(hours: float) -> list[str]:
    total = sum(PAPER_MINUTES.values())
    n = max(len(PAPER_MINUTES), round(hours * 3600 / TAKE_S))
    return [f"{s}/sim-{i:03d}" for s, m in PAPER_MINUTES.items() for i in range(max(1, round(n * m / total)))]


def _table(stderr: str) -> dict[str, dict]:
    """Stage rows of a2f's timing table: seconds and peak RSS (MiB)."""
    rows = {}
    for line in stderr.splitlines():
        m = re.match(r"^(\w+)\s+\d+\s+(\d+)\s+\d+\s+\d+\s+\d+\s+(?:\d+\s+)?(\S+)\s+(?:(\d+) MiB|-)\s*$", line)
        if m and m.group(1) in INGEST:
            rows[m.group(1)] = {"ran": int(m.group(2)), "s": _seconds(m.group(3)),
                                "peak_rss_mib": int(m.group(4)) if m.group(4) else None}
    return rows


def _seconds(text: str) -> float:
    if text == "-":
        return 0.0
    m = re.match(r"^(?:(\d+)m)?([\d.]+)s$", text)  # a2f's "12.3s" or "1m05s"
    return (int(m.group(1) or 0) * 60 + float(m.group(2))) if m else float("nan")


def ingest(hours: float, jobs: int, tmp: Path) -> dict:
    """One size: capture untimed, then the ingest stages timed by the runner."""
    ws = tmp / f"ws-{hours:g}h"
    a2f = [sys.executable, "-m", "dag.cli", "-C", str(ws)]
    subprocess.run([sys.executable, "-m", "dag.cli", "init", str(ws)], check=True, capture_output=True, cwd=REPO)
    takes = _takes(hours)
    sets = ["--set", f"capture.takes=[{', '.join(takes)}]", "--set", "capture.video=none"]
    t0 = time.perf_counter()
    subprocess.run([*a2f, "run", "capture", "-j", str(jobs), *sets], check=True, capture_output=True, cwd=REPO)
    capture_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    proc = subprocess.run([*a2f, "run", "shard", "-j", str(jobs), *sets], check=True, capture_output=True, text=True,
                          cwd=REPO)
    wall = time.perf_counter() - t0
    true_h = session_hours(ws)
    stages = _table(proc.stderr)
    for row in stages.values():
        row["s_per_hour"] = row["s"] / true_h
        row["x_real_time"] = true_h * 3600 / row["s"] if row["s"] else None
    return {"hours_asked": hours, "hours": true_h, "takes": len(takes), "capture_s": capture_s, "wall_s": wall,
            "ingest_s": sum(r["s"] for r in stages.values()), "stages": stages, "ws": str(ws)}


def loader(ws: str) -> dict:
    """Training's loader over one workspace's shards (the take cache, then one epoch of ContiguousRuns), in fresh
    processes: the first fills the cache, the second, measured, loads from it as every later training run does."""
    env = {"PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    argv = [sys.executable, "-c", LOADER, str(Path(ws) / "shards"), str(Path(ws) / ".a2f" / "cache" / "takes")]
    results = []
    for _ in range(2):
        proc = subprocess.run(argv, capture_output=True, text=True, cwd=REPO, env=env)
        if proc.returncode != 0:
            raise SystemExit(f"loader run failed: {proc.stderr.strip().splitlines()[-1]}")
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    results[1]["first_load"] = {"load_s": results[0]["load_s"], "VmHWM": results[0]["end"]["VmHWM"]}
    return results[1]


def plot(results: list[dict], path: Path) -> None:
    """Seconds per hour per stage, and peak RSS per stage, against session hours."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 4.2))
    hours = [r["hours"] for r in results]
    for stage in INGEST:
        ax1.plot(hours, [r["stages"].get(stage, {}).get("s_per_hour", float("nan")) for r in results], "o-", label=stage)
        ax2.plot(hours, [r["stages"].get(stage, {}).get("peak_rss_mib") or float("nan") for r in results], "o-", label=stage)
    ax1.plot(hours, [r["ingest_s"] / r["hours"] for r in results], "k^-", label="ingest (sum)")
    ax1.set(xlabel="hours of session", ylabel="seconds per hour of session", title="Ingest cost per hour", xscale="log")
    ax2.set(xlabel="hours of session", ylabel="MiB", title="Peak RSS of the largest item", xscale="log")
    ax3.plot(hours, [r["loader"]["end"]["RssAnon"] for r in results], "o-", label="anonymous RSS after an epoch")
    ax3.plot(hours, [r["loader"]["end"]["RssFile"] for r in results], "s-", label="file-backed RSS (libraries, cache pages)")
    ax3b = ax3.twinx()
    ax3b.plot(hours, [r["loader"]["windows_per_s"] / 1000 for r in results], "r--", label="k windows/s")
    ax3b.set_ylabel("k windows/s", color="r")
    ax3.set(xlabel="hours loaded", ylabel="MiB", title="Loader: memory and speed", xscale="log")
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    for ax in (ax1, ax2, ax3):
        ax.set_xticks([round(h, 2) for h in hours])
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", default="0.5,1,2,4", help="sizes, comma-separated hours of session")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "scale.json"))
    ap.add_argument("--plot", default=str(REPO / "bench" / "results" / "scale.png"))
    ap.add_argument("--replot", action="store_true", help="only draw the plot again from --out")
    args = ap.parse_args()
    if args.replot:
        plot(json.loads(Path(args.out).read_text())["results"], Path(args.plot))
        return
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for hours in (float(h) for h in args.hours.split(",")):
            r = ingest(hours, args.jobs, Path(tmp))
            r["loader"] = loader(r.pop("ws"))
            results.append(r)
            print(f"{r['hours']:.2f} h ({r['takes']} takes; capture {r['capture_s']:.0f} s, not counted): ingest "
                  f"{r['ingest_s']:.1f} s = {r['ingest_s'] / r['hours']:.1f} s per hour, "
                  f"{r['hours'] * 3600 / r['ingest_s']:.0f}x real time", flush=True)
            for stage, row in r["stages"].items():
                print(f"    {stage:<9} {row['s']:6.1f} s  {row['s_per_hour']:6.1f} s/h  "
                      f"{row['x_real_time'] or 0:7.0f}x  peak RSS {row['peak_rss_mib']} MiB")
            lo = r["loader"]
            print(f"    loader (training's, from the take cache): {lo['windows']} windows, {lo['windows_per_s']:.0f} windows/s;"
                  f" anonymous RSS {lo['start']['RssAnon']:.0f} MiB at start (torch), {lo['after_load']['RssAnon']:.0f} "
                  f"after load, {lo['end']['RssAnon']:.0f} after an epoch; file-backed {lo['end']['RssFile']:.0f} "
                  f"MiB (libraries and mapped cache pages: shared, reclaimable); first load (filling the cache) {lo['first_load']['load_s']:.1f} s, peak RSS "
                  f"{lo['first_load']['VmHWM']:.0f} MiB", flush=True)
    per_hour = [r["ingest_s"] / r["hours"] for r in results]
    spread = max(per_hour) / min(per_hour) - 1
    print(f"ingest seconds per hour: {min(per_hour):.1f} to {max(per_hour):.1f} ({spread:.0%} spread; goal: within 15%)")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"jobs": args.jobs, "results": results, "spread": spread}, indent=1) + "\n")
    plot(results, Path(args.plot))
    print(f"wrote {args.out} and {args.plot}")


if __name__ == "__main__":
    main()
