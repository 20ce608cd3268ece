"""No-op `a2f run` / `a2f status` on workspaces of 10,000 to 100,000 files, against hashing every file and DVC.

Usage: python bench/runner_noop.py [--files 10000,30000,100000] [--kb 10] [--dir DIR] [--out FILE]
For each size: files of KB kilobytes in 100 folders, one stage depending on the folder; prints seconds and ratios
measured in this one process run; DVC (`dvc status`, `dvc repro`) is measured on a copy when `dvc` is on PATH.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

PIPELINE = """stages:
  count:
    call: noop:count
    deps: [data/]
    outs: [count.txt]
"""
NOOP = """def count(params, ctx):
    ctx.outs[0].write_text(str(sum(1 for _ in ctx.deps[0].rglob('*'))))
"""


def make_workspace(root: Path, files: int, kb: int) -> None:
    """Write `files` files of `kb` kilobytes of random bytes in 100 folders."""
    size = kb * 1000
    block = os.urandom(size + 4096)
    for i in range(files):
        d = root / "data" / f"d{i % 100:03d}"
        d.mkdir(parents=True, exist_ok=True)
        off = (i * 7919) % 4096
        (d / f"f{i:05d}.bin").write_bytes(i.to_bytes(8, "little") + block[off:off + size - 8])
    (root / "pipelines.yaml").write_text(PIPELINE)
    (root / "noop.py").write_text(NOOP)
    old = time.time() - 3600  # settled files, as in a workspace at rest
    for p in (root / "data").rglob("*.bin"):
        os.utime(p, (old, old))


# Users' installs keep bytecode caches; a sandbox that disables them would time compilation instead.
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed(argv: list[str], cwd: Path, repeat: int = 5) -> float:
    """Median wall time of a command."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(argv, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def alternating(commands: list[list[str]], cwd: Path, repeat: int = 7) -> list[float]:
    """Median wall time of each command, run in turn `repeat` times (so neither gains from running first)."""
    times: list[list[float]] = [[] for _ in commands]
    for _ in range(repeat):
        for argv, out in zip(commands, times):
            t0 = time.perf_counter()
            subprocess.run(argv, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
            out.append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]


def hash_all(root: Path, algo: str) -> float:
    """Seconds to read and hash every file (page cache warm)."""
    t0 = time.perf_counter()
    for p in sorted((root / "data").rglob("*.bin")):
        if algo == "md5":
            hashlib.md5(p.read_bytes()).hexdigest()
        else:
            import xxhash

            xxhash.xxh3_128(p.read_bytes()).hexdigest()
    return time.perf_counter() - t0


def measure(base: Path, files: int, kb: int) -> list[tuple[str, float]]:
    """Rows of (what, seconds) for one workspace size."""
    ws = base / f"ws-{files}"
    shutil.rmtree(ws, ignore_errors=True)
    ws.mkdir(parents=True)
    make_workspace(ws, files, kb)
    a2f = [sys.executable, "-m", "dag.cli", "-C", str(ws)]
    env_ok = subprocess.run([*a2f, "run"], cwd=REPO, capture_output=True, text=True, env=ENV)
    assert env_ok.returncode == 0, env_ok.stderr
    md5 = min(hash_all(ws, "md5") for _ in range(2))
    xxh = min(hash_all(ws, "xxh3") for _ in range(2))
    cache = ws / ".a2f" / "hashcache.json"

    def cold(cmd: str) -> float:
        times = []
        for _ in range(3):
            cache.unlink(missing_ok=True)
            (ws / ".a2f" / "pathcache.json").unlink(missing_ok=True)  # and the deps' own hashes
            t0 = time.perf_counter()
            subprocess.run([*a2f, cmd], cwd=REPO, check=True, capture_output=True, env=ENV)
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    rows = [("md5 of every file (page cache)", md5), ("xxh3 of every file (page cache)", xxh),
            ("python startup alone", timed([sys.executable, "-c", "pass"], REPO)),
            ("a2f status, cold hash cache", cold("status")), ("a2f run no-op, cold hash cache", cold("run")),
            *zip(("a2f status, warm hash cache", "a2f run no-op, warm hash cache"),
                 alternating([[*a2f, "status"], [*a2f, "run"]], REPO))]
    dvc = shutil.which("dvc") or str(Path(sys.executable).with_name("dvc"))
    if Path(dvc).is_file():
        dws = base / f"dvc-{files}"
        shutil.rmtree(dws, ignore_errors=True)
        shutil.copytree(ws / "data", dws / "data")
        (dws / "noop.py").write_text("import pathlib,sys\npathlib.Path('count.txt').write_text('x')\n")
        subprocess.run(["git", "init", "-q"], cwd=dws, check=True)
        subprocess.run([dvc, "init", "-q"], cwd=dws, check=True)
        (dws / "dvc.yaml").write_text(f"stages:\n  count:\n    cmd: {sys.executable} noop.py\n    deps: [data]\n    outs: [count.txt]\n")
        t0 = time.perf_counter()
        subprocess.run([dvc, "repro", "-q"], cwd=dws, check=True, capture_output=True)
        rows.append(("dvc repro, first run", time.perf_counter() - t0))
        rows.extend(zip(("dvc status, warm", "dvc repro no-op, warm"), alternating([[dvc, "status"], [dvc, "repro"]], dws, 5)))
        shutil.rmtree(dws, ignore_errors=True)
    shutil.rmtree(ws, ignore_errors=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", default="10000,30000,100000", help="workspace sizes, comma-separated file counts")
    ap.add_argument("--kb", type=int, default=10, help="kilobytes per file")
    ap.add_argument("--dir", default=None, help="where to build the workspaces (default: a temp folder)")
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "runner_noop.json"))
    args = ap.parse_args()
    base = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="a2f-bench-"))
    results = {}
    for files in (int(n) for n in args.files.split(",")):
        rows = measure(base, files, args.kb)
        results[files] = dict(rows)
        md5, by = rows[0][1], dict(rows)
        width = max(len(r[0]) for r in rows)
        print(f"{files} files of {args.kb} kB ({files * args.kb / 1e6:.1f} GB)")
        print(f"  {'measure'.ljust(width)}  seconds  vs md5-all")
        for name, secs in rows:
            print(f"  {name.ljust(width)}  {secs:7.3f}  {secs / md5:8.3f}x")
        noop = by["a2f run no-op, warm hash cache"]
        line = f"  warm no-op run {noop:.3f} s ({'under' if noop < 1 else 'NOT under'} 1 s)"
        if "dvc status, warm" in by:
            line += (f"; dvc status {by['dvc status, warm'] / noop:.1f}x the no-op run and "
                     f"{by['dvc status, warm'] / by['a2f status, warm hash cache']:.1f}x a2f status, "
                     f"dvc repro no-op {by['dvc repro no-op, warm'] / noop:.1f}x a2f run no-op")
        print(line, flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"kb_per_file": args.kb, "results": results}, indent=1) + "\n")
    shutil.rmtree(base, ignore_errors=True) if not args.dir else None


if __name__ == "__main__":
    main()
