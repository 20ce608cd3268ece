"""MFCC windows per second: one vectorised pass over a take vs each 2.13 s window on its own (the paper's way).

Usage: python bench/features.py [--seconds S]
Both paths run in this process on the same real speech; the ratio is the figure to read. The baseline is
per-window extraction as the paper describes it: for each video frame, the MFCCs of its own 64-frame (2.13 s)
window computed from that window's audio, so every feature frame is recomputed for each of the 64 windows it
falls in. The whole-take pass computes each feature frame once and serves windows as views into it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dataset.features.mfcc import FeatureParams, mfcc, windows  # noqa: E402
from dataset.rates import SAMPLES_PER_FRAME  # noqa: E402


def speech(seconds: float) -> np.ndarray:
    """Real speech from the synthetic performer's voice, at 44.1 kHz."""
    import soxr

    from capture.sim.performer import speak

    audio, rate, _, _ = speak("F1", seconds, 1, 0)
    y = soxr.resample(audio.astype(np.float64) / 32768, rate, 44100)
    return y[: len(y) // SAMPLES_PER_FRAME * SAMPLES_PER_FRAME]


def per_window(y: np.ndarray, frames: list[int], p: FeatureParams) -> np.ndarray:
    """Each frame's 64-frame window computed from its own 2.13 s of audio."""
    half = p.window_frames // 2
    out = []
    for k in frames:
        lo = (k - half) * SAMPLES_PER_FRAME
        seg = y[max(lo, 0): (k + p.window_frames - half) * SAMPLES_PER_FRAME]
        if lo < 0:
            seg = np.pad(seg, (-lo, 0))
        out.append(mfcc(seg, p.window_frames, p))
    return np.stack(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--sample-windows", type=int, default=300, help="windows timed on the per-window path")
    args = ap.parse_args()
    p = FeatureParams()
    y = speech(args.seconds)
    k = len(y) // SAMPLES_PER_FRAME
    mfcc(y[: 44100], 30, p)  # warm-up
    t0 = time.perf_counter()
    feats = mfcc(y, k, p)
    w = windows(feats, p)
    batch = np.ascontiguousarray(w[:1000])  # materialise some windows, as a loader would
    whole = time.perf_counter() - t0
    frames = list(np.linspace(40, k - 40, args.sample_windows).astype(int))
    t0 = time.perf_counter()
    per_window(y, frames, p)
    single = (time.perf_counter() - t0) / len(frames)
    rate_whole = k / whole
    rate_single = 1 / single
    print(f"audio: {len(y) / 44100:.0f} s, {k} video frames, {p.dim} features x {p.window_frames} frames per window")
    print(f"baseline: each window on its own, as the paper extracts them: the {p.window_frames} feature frames of a "
          f"window computed from its {p.window_frames * SAMPLES_PER_FRAME / 44100:.2f} s of audio, so every feature frame "
          f"is recomputed {p.window_frames} times (once per window it falls in); the whole-take pass computes each once")
    print(f"whole-take vectorised : {rate_whole:10.0f} windows/s ({1000 / rate_whole:.4f} ms per window)")
    print(f"each window separately: {rate_single:10.0f} windows/s ({1000 * single:.3f} ms per window; paper: 0.52 ms)")
    print(f"ratio: {rate_whole / rate_single:.0f}x (target >= 50x); batch of 1000 windows {batch.nbytes / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
