"""Windows per second from shards into torch tensors, and shard bytes per hour against 2496-float rows.

Usage: python bench/loader.py [--minutes M]
Builds a small shard dataset from simulated takes (audio + solver only), then times the loaders.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=4.0, help="minutes per subset (F1, M1)")
    args = ap.parse_args()
    import torch
    from torch.utils.data import DataLoader

    from dataset.shards.loader import ContiguousRuns, FrameWindows, collate_batch, load_takes

    with tempfile.TemporaryDirectory() as tmp:
        ws = Path(tmp) / "ws"
        a2f = [sys.executable, "-m", "dag.cli", "-C", str(ws)]
        subprocess.run([sys.executable, "-m", "dag.cli", "init", str(ws)], check=True, capture_output=True)
        n = int(round(args.minutes))
        takes = ", ".join(f"{s}/sim-{i:03d}" for s in ("F1", "M1") for i in range(n))
        subprocess.run([*a2f, "run", "-j", "2", "--set", f"capture.takes=[{takes}]", "--set", "capture.video=none"],
                       check=True, capture_output=True, cwd=REPO)
        shards = ws / "shards"
        shard_bytes = sum(f.stat().st_size for f in shards.rglob("*.parquet"))
        data = load_takes(shards)
        frames = sum(len(t.valid) for t in data)
        hours = frames / 30 / 3600
        dense = frames * 2496 * 4  # float32 rows of the paper's 2496-value input, uncompressed
        print(f"{len(data)} takes, {frames} frames ({hours * 60:.1f} min)")
        print(f"shard bytes per hour: {shard_bytes / hours / 1e6:.1f} MB; 2496-float rows: {dense / hours / 1e6:.0f} MB "
              f"({dense / shard_bytes:.0f}x larger)")
        torch.set_num_threads(2)
        ds = FrameWindows(data)
        for workers in (0, 2):
            loader = DataLoader(ds, batch_size=100, shuffle=True, collate_fn=collate_batch, num_workers=workers,
                                persistent_workers=workers > 0, prefetch_factor=8 if workers else None)
            t0 = time.perf_counter()
            count = 0
            for _ in range(3):
                for xb, yb, mb in loader:
                    count += len(xb)
            rate = count / (time.perf_counter() - t0)
            print(f"FrameWindows, batch 100, {workers} workers: {rate:10.0f} windows/s (target >= 100,000)")
        runs = ContiguousRuns(data, run_length=32)
        for workers in (0, 2):
            loader = DataLoader(runs, batch_size=4, num_workers=workers, persistent_workers=workers > 0)
            t0 = time.perf_counter()
            count = 0
            for _ in range(3):
                for xb, *_ in loader:
                    count += xb.shape[0] * xb.shape[1]
            rate = count / (time.perf_counter() - t0)
            print(f"ContiguousRuns, 4 runs of 32, {workers} workers: {rate:10.0f} windows/s")


if __name__ == "__main__":
    main()
