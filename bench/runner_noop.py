"""No-op `a2f run` / `a2f status` on a 10,000-file, 1 GB workspace, against hashing every file.

Usage: python bench/runner_noop.py [--files N] [--mb M] [--dir DIR]
Prints seconds and ratios, measured in this one process run; DVC is measured too when `dvc` is on PATH.
"""

from __future__ import annotations

import argparse
import hashlib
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


def make_workspace(root: Path, files: int, total_mb: int) -> None:
    """Write `files` files of random bytes, `total_mb` MB in all, in 100 folders."""
    size = total_mb * 1_000_000 // files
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--files", type=int, default=10_000)
    ap.add_argument("--mb", type=int, default=1000)
    ap.add_argument("--dir", default=None, help="where to build the workspace (default: a temp folder)")
    args = ap.parse_args()
    base = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="a2f-bench-"))
    ws = base / "ws"
    shutil.rmtree(ws, ignore_errors=True)
    ws.mkdir(parents=True)
    print(f"workspace: {ws} ({args.files} files, {args.mb} MB)")
    make_workspace(ws, args.files, args.mb)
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
            t0 = time.perf_counter()
            subprocess.run([*a2f, cmd], cwd=REPO, check=True, capture_output=True, env=ENV)
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    cold_status = cold("status")
    cold_run = cold("run")
    warm_status = timed([*a2f, "status"], REPO)
    warm_run = timed([*a2f, "run"], REPO)
    startup = timed([sys.executable, "-c", "pass"], REPO)

    rows = [
        ("md5 of every file (page cache)", md5),
        ("xxh3 of every file (page cache)", xxh),
        ("python startup alone", startup),
        ("a2f status, cold hash cache", cold_status),
        ("a2f run no-op, cold hash cache", cold_run),
        ("a2f status, warm hash cache", warm_status),
        ("a2f run no-op, warm hash cache", warm_run),
    ]
    dvc = shutil.which("dvc")
    if dvc:
        dws = base / "dvc"
        shutil.rmtree(dws, ignore_errors=True)
        shutil.copytree(ws / "data", dws / "data")
        (dws / "noop.py").write_text("import pathlib,sys\npathlib.Path('count.txt').write_text('x')\n")
        subprocess.run(["git", "init", "-q"], cwd=dws, check=True)
        subprocess.run([dvc, "init", "-q"], cwd=dws, check=True)
        (dws / "dvc.yaml").write_text(f"stages:\n  count:\n    cmd: {sys.executable} noop.py\n    deps: [data]\n    outs: [count.txt]\n")
        t0 = time.perf_counter()
        subprocess.run([dvc, "repro", "-q"], cwd=dws, check=True, capture_output=True)
        rows.append(("dvc repro, first run", time.perf_counter() - t0))
        rows.append(("dvc status, warm", timed([dvc, "status"], dws, 3)))
        rows.append(("dvc repro no-op, warm", timed([dvc, "repro"], dws, 3)))
    width = max(len(r[0]) for r in rows)
    print(f"{'measure'.ljust(width)}  seconds  vs md5-all")
    for name, secs in rows:
        print(f"{name.ljust(width)}  {secs:7.3f}  {secs / md5:8.3f}x")
    print(f"warm no-op run is {md5 / warm_run:.1f}x faster than md5 of all files; target < 0.25 s: "
          f"{'met' if warm_run < 0.25 else 'NOT met'} ({warm_run:.3f} s)")
    if dvc:
        dvc_noop = rows[-1][1]
        print(f"vs dvc repro no-op: {dvc_noop / warm_run:.1f}x")
    if not args.dir:
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
