"""`a2f takes` on a workspace of N ingested takes, beside `a2f status` on the same workspace.

Usage: python bench/takes.py [--takes 1000] [--dir DIR]
One real take is simulated and ingested (import, align, qa, features, shard); N-1 more are made from its
records by hard links (same bytes, so the lock entries and hash-cache entries cloned for them are true), then
`a2f qa` and `a2f shard` run for real over all N. Prints the median of 3 wall times of each command, run as a
user runs it (a fresh process), and the ratio; writes bench/results/takes.json.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
STAGES = ("import", "align", "features")
FOLDERS = ("raw", "imported", "aligned", "features")


def a2f(ws: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), *args], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise SystemExit(f"a2f {' '.join(args)} failed: {proc.stderr.strip()[-400:]}")
    return proc


def seed_take(ws: Path) -> str:
    """One simulated 45 s take, ingested for real; its take id."""
    a2f(ws.parent, "init", str(ws), "--no-simulator")
    a2f(ws, "simulate", str(ws / "raw"), "--subsets", "F1", "--minutes", "0.75", "--take-seconds", "45", "--video", "none", "-j", "1")
    a2f(ws, "run", "shard")
    time.sleep(2.1)  # past the hash cache's racy window: status caches every file's hash, as on a day-old workspace
    a2f(ws, "status")
    return "F1/sim-000"


def clone(ws: Path, src: str, n: int) -> list[str]:
    """n-1 more takes F1/tNNNN whose files are hard links of the seed take's."""
    takes = [f"F1/t{i:04d}" for i in range(1, n)]
    for take in takes:
        for folder in FOLDERS:
            for f in sorted((ws / folder / src).iterdir()):
                dest = ws / folder / take / f.name
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.link(f, dest)
    return takes


def clone_records(ws: Path, src: str, takes: list[str]) -> None:
    """Lock entries (definition hashes recomputed for each item) and hash-cache entries of the cloned takes."""
    from dag import spec
    from dag.lockfile import Lockfile

    pipeline = spec.load(ws)
    lock = Lockfile(ws)
    items = {(i.stage, i.key): i for name in STAGES for i in spec.expand(pipeline, pipeline.stages[name])}
    for name in STAGES:
        entry = lock.get(name, src)
        for take in takes:
            text = json.dumps(entry).replace(f"/{src}/", f"/{take}/")
            new = json.loads(text)
            new["definition"] = items[(name, take)].definition_hash()
            lock.set(name, take, new, True)
    lock.save(list(pipeline.stages))
    cache_path = ws / ".a2f" / "hashcache.json"
    cache = json.loads(cache_path.read_text())
    files = cache["files"]
    for key in [k for k in files if f"/{src}/" in k]:
        for take in takes:
            files[key.replace(f"/{src}/", f"/{take}/")] = copy.copy(files[key])
    cache_path.write_text(json.dumps(cache))


def timed(ws: Path, *args: str, runs: int = 3) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        a2f(ws, *args)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--takes", type=int, default=1000)
    ap.add_argument("--dir", help="build the workspace here (default: a temp folder)")
    args = ap.parse_args()
    base = Path(args.dir or tempfile.mkdtemp(prefix="a2f-takes-"))
    ws = base / "ws"
    src = seed_take(ws)
    takes = clone(ws, src, args.takes)
    clone_records(ws, src, takes)
    a2f(ws, "run", "shard")  # qa and shard over all takes, for real
    rows = json.loads(a2f(ws, "takes", "--format", "json").stdout)
    assert len(rows) == args.takes and all(r["features"] == "done" for r in rows), rows[:2]
    result = {"takes": args.takes, "takes_table_s": timed(ws, "takes"), "takes_json_s": timed(ws, "takes", "--format", "json"),
              "show_s": timed(ws, "show", takes[-1]), "status_s": timed(ws, "status"), "version_s": timed(ws, "--version")}
    result["takes_vs_status"] = round(result["status_s"] / result["takes_table_s"], 2)
    for k, v in result.items():
        print(f"{k:18s} {v:.3f}" if isinstance(v, float) else f"{k:18s} {v}")
    out = REPO / "bench" / "results" / "takes.json"
    out.write_text(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in result.items()}, indent=2) + "\n")
    print(f"wrote {out.relative_to(REPO)}; `a2f --version` (process start and CLI import) is the floor of every command")


if __name__ == "__main__":
    main()
