"""Face behaviour not driven by the lips: blinks, brows following pitch and stress, gaze, head motion."""

from __future__ import annotations

import numpy as np


def pitch_track(audio: np.ndarray, rate: int, times: np.ndarray, fmin: float = 70.0, fmax: float = 400.0) -> np.ndarray:
    """F0 in Hz at each time (0 where unvoiced), by normalised autocorrelation over 40 ms frames."""
    win = int(0.04 * rate)
    x = audio.astype(np.float32) / 32768.0
    pad = np.pad(x, (win, win))
    starts = np.clip((times * rate).astype(np.int64), 0, len(x)) + win - win // 2
    frames = np.lib.stride_tricks.sliding_window_view(pad, win)[np.clip(starts, 0, len(pad) - win)]
    frames = frames - frames.mean(axis=1, keepdims=True)
    n = 1 << int(np.ceil(np.log2(2 * win)))
    spec = np.fft.rfft(frames * np.hanning(win)[None, :], n=n)
    ac = np.fft.irfft(np.abs(spec) ** 2, n=n)[:, :win]
    energy = ac[:, :1] + 1e-9
    ac = ac / energy
    lo, hi = int(rate / fmax), min(int(rate / fmin), win - 1)
    lag = lo + np.argmax(ac[:, lo:hi], axis=1)
    peak = ac[np.arange(len(lag)), lag]
    loud = energy[:, 0] > 1e-4 * win
    return np.where((peak > 0.35) & loud, rate / lag, 0.0)


def smooth(x: np.ndarray, frames: float) -> np.ndarray:
    """Causal-free Gaussian smoothing along axis 0 with sigma `frames`."""
    if frames <= 0:
        return x
    r = int(3 * frames) + 1
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / frames) ** 2)
    k /= k.sum()
    xp = np.pad(x, [(r, r)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    if x.ndim == 1:
        return np.convolve(xp, k, mode="valid")
    return np.stack([np.convolve(xp[:, j], k, mode="valid") for j in range(x.shape[1])], axis=1)


def blinks(n: int, fps: float, rng: np.random.Generator, rate_per_s: float = 0.28) -> np.ndarray:
    """EyeBlink_L/R curves (n, 2), 0-100: Poisson onsets, ~150 ms closures, slight asymmetry."""
    out = np.zeros((n, 2), np.float32)
    t = rng.exponential(1 / rate_per_s)
    dur = 0.15
    while t * fps < n:
        k0 = int(t * fps)
        length = max(3, int(round(dur * fps * rng.uniform(0.8, 1.4))))
        shape = np.sin(np.linspace(0, np.pi, length)) ** 0.7 * rng.uniform(85, 100)
        k1 = min(n, k0 + length)
        out[k0:k1, 0] = np.maximum(out[k0:k1, 0], shape[: k1 - k0])
        out[k0:k1, 1] = np.maximum(out[k0:k1, 1], shape[: k1 - k0] * rng.uniform(0.9, 1.0))
        t += max(0.3, rng.exponential(1 / rate_per_s))
    return out


def brows(f0: np.ndarray, stress: np.ndarray, fps: float, base_hz: float, rng: np.random.Generator) -> np.ndarray:
    """BrowsU_C, BrowsU_L, BrowsU_R, BrowsD_L, BrowsD_R (n, 5): raised with pitch above the speaker's base and on stress."""
    voiced = f0 > 0
    semis = np.where(voiced, 12 * np.log2(np.maximum(f0, 1) / base_hz), 0.0)
    lift = smooth(np.clip(semis, 0, 8) * 6 + stress * 25, fps * 0.08)
    lift = np.clip(lift + rng.normal(0, 1.0, len(lift)), 0, 100)
    frown = np.clip(smooth(np.clip(-semis, 0, 6) * 4, fps * 0.1), 0, 100)
    return np.stack([lift, lift * 0.7, lift * 0.75, frown, frown * 0.9], axis=1).astype(np.float32)


def gaze(n: int, fps: float, rng: np.random.Generator) -> np.ndarray:
    """EyeDown, EyeIn, EyeOut, EyeUp for L and R (n, 8): fixations with saccades every ~1 s."""
    out = np.zeros((n, 4), np.float32)
    k = 0
    while k < n:
        hold = max(2, int(rng.exponential(1.0) * fps))
        h, v = rng.normal(0, 12), rng.normal(0, 8)
        out[k:k + hold] = [max(-v, 0), max(h, 0), max(-h, 0), max(v, 0)]
        k += hold
    out = smooth(out, 1.0)
    # left eye In = right eye Out for a shared gaze direction
    left = out
    right = out[:, [0, 2, 1, 3]]
    return np.clip(np.concatenate([left, right], axis=1), 0, 100).astype(np.float32)


def head_pose(n: int, fps: float, stress: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Head rotation (degrees) and translation (mm) (n, 6): slow sway plus nods on stressed syllables."""
    walk = smooth(rng.normal(0, 1, (n, 6)).cumsum(axis=0) * 0.05, fps * 0.5)
    walk -= walk.mean(axis=0, keepdims=True)
    scale = np.array([3.0, 4.0, 2.0, 4.0, 3.0, 5.0])
    pose = walk * scale / (np.abs(walk).max(axis=0, keepdims=True) + 1e-6)
    pose[:, 0] += smooth(stress * 3.0, fps * 0.1)  # nod (pitch) with stress
    return pose.astype(np.float32)
