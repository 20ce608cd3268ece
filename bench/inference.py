"""Per-window latency and throughput of the attention BiLSTM, hidden 128/256/512, on this machine's CPU.

Usage: python bench/inference.py [--threads 2]
Batched (256 windows), single window (batch 1, the latency of one new frame), and the streaming path
(100 ms chunks: features and network), beside the paper's 0.14 ms network + 0.52 ms features per window
on a GTX 1080. Untrained weights: timing does not depend on them. Pass --cuda to time a GPU too.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dataset.features import FeatureParams  # noqa: E402
from capture.rigs import builtin  # noqa: E402
from training.infer import Animator, Streamer  # noqa: E402
from training.models.nets import BiLSTMAttention  # noqa: E402


def timed(fn, repeat: int) -> float:
    """Median seconds of `fn()`."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cuda", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    devices = ["cpu"] + (["cuda"] if args.cuda and torch.cuda.is_available() else [])
    audio = (np.random.default_rng(0).normal(0, 0.1, 44100 * 10)).astype(np.float32)
    print(f"torch {torch.__version__}, {args.threads} CPU threads; paper (GTX 1080): 0.14 ms network + 0.52 ms features per window")
    print("device  hidden  batched_ms/window  windows/s  single_ms  stream_ms/frame(features+net)")
    for device in devices:
        for hidden in (128, 256, 512):
            net = BiLSTMAttention(39, hidden, max(32, hidden // 2)).eval().to(device)
            xb = torch.randn(256, 64, 39, device=device)
            x1 = torch.randn(1, 64, 39, device=device)

            def run(x):
                with torch.no_grad():
                    net(x)
                if device == "cuda":
                    torch.cuda.synchronize()

            batched = timed(lambda: run(xb), 5) / 256
            single = timed(lambda: run(x1), 20)
            stream = float("nan")
            if device == "cpu":
                a = Animator(net, torch.zeros(39), torch.ones(39), FeatureParams(), "bilstm_attn", builtin("faceshift51"))
                s = Streamer(a)
                chunk = 4410
                for i in range(0, len(audio), chunk):
                    s.push(audio[i:i + chunk], final=i + chunk >= len(audio))
                stream = float(np.median(s.compute_s))
            print(f"{device:>6}  {hidden:>6}  {1000 * batched:17.3f}  {1 / batched:9.0f}  {1000 * single:9.2f}  {1000 * stream:12.2f}")


if __name__ == "__main__":
    main()
