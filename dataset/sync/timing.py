"""Pure alignment math: clock fits, the 30 FPS grid, gap handling, and the audio/mouth offset check."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dataset.rates import FPS, SAMPLE_RATE, SAMPLES_PER_FRAME

FLAT = 1e-9  # a rate of change spread less than this is a constant's rounding residue (digital silence, a still mouth)


def fit_clock(samples: np.ndarray, times: np.ndarray) -> tuple[float, float]:
    """Capture time of sample 0 and the true sample rate, from (sample index, host time) stamps.

    Host stamps arrive late by a variable amount, never early, so the fit is repeated on the points
    at or below the first line: the lower envelope is the clock.
    """
    x = samples.astype(np.float64)
    y = times.astype(np.float64)
    keep = np.ones(len(x), bool)
    for _ in range(3):
        slope, icept = np.polyfit(x[keep], y[keep], 1)
        resid = y - (icept + slope * x)
        keep = resid <= np.quantile(resid[keep], 0.5)
        if keep.sum() < 10:
            break
    slope, icept = np.polyfit(x[keep], y[keep], 1)
    return float(icept), float(1.0 / slope)


def fit_frame_period(frames: np.ndarray, times: np.ndarray) -> float:
    """Seconds per camera sequence number, fitted over the whole take."""
    if len(frames) < 2:
        return 1.0 / FPS
    slope, _ = np.polyfit(frames.astype(np.float64), times.astype(np.float64), 1)
    return float(slope)


def grid(t_first: float, t_last: float, fps: float = FPS) -> np.ndarray:
    """Capture times of an exact `fps` grid from the first frame to the last."""
    count = int(np.floor((t_last - t_first) * fps + 1e-6)) + 1
    return t_first + np.arange(count) / fps


@dataclass
class GridResult:
    """Blendshapes on the grid."""

    values: np.ndarray  # (K, channels) float32
    valid: np.ndarray  # (K,) bool
    interpolated: np.ndarray  # (K,) bool: bridged a gap of missing or lost frames


def to_grid(times: np.ndarray, values: np.ndarray, ok: np.ndarray, grid_t: np.ndarray, max_gap_frames: int,
            fps: float = FPS) -> GridResult:
    """Linear interpolation of the rows marked `ok` onto `grid_t`; gaps over `max_gap_frames` are masked.

    Sources faster than the grid (60 FPS Live Link) are first smoothed with a symmetric triangular
    kernel one grid period wide each side, so the 30 FPS curves are not aliased and not shifted.
    """
    t = times[ok]
    v = values[ok].astype(np.float64)
    k = len(grid_t)
    out = np.zeros((k, values.shape[1]), np.float32)
    if len(t) < 2:
        return GridResult(out, np.zeros(k, bool), np.zeros(k, bool))
    period = float(np.median(np.diff(times))) if len(times) > 1 else 1 / fps
    ratio = (1 / fps) / period
    if ratio > 1.5:
        half = int(round(ratio)) - 1
        kernel = np.r_[np.arange(1, half + 2), np.arange(half, 0, -1)].astype(np.float64)
        kernel /= kernel.sum()
        v = np.stack([np.convolve(np.pad(v[:, j], (half, half), mode="edge"), kernel, "valid")
                      for j in range(v.shape[1])], axis=1)
    right = np.searchsorted(t, grid_t, side="left")
    right = np.clip(right, 1, len(t) - 1)
    left = right - 1
    t0, t1 = t[left], t[right]
    span = t1 - t0
    inside = (grid_t >= t[0] - 1e-9) & (grid_t <= t[-1] + 1e-9)
    w = np.clip((grid_t - t0) / np.where(span > 0, span, 1), 0, 1)[:, None]
    out[:] = (v[left] * (1 - w) + v[right] * w).astype(np.float32)
    gap = span - period  # time of missing samples between the neighbours
    bridged = gap > 0.5 * period
    valid = inside & (gap <= max_gap_frames / fps + 0.5 * period)
    return GridResult(out, valid, valid & bridged)


def energy_envelope(audio: np.ndarray, hop: int) -> np.ndarray:
    """Log RMS energy per `hop` samples."""
    n = len(audio) // hop
    frames = audio[: n * hop].reshape(n, hop).astype(np.float64)
    return np.log(np.sqrt((frames ** 2).mean(axis=1)) + 1e-5)


@dataclass
class OffsetEstimate:
    """How far the placed audio sits from where the mouth says it should."""

    residual_s: float  # the placed audio is late by this much (beyond the expected mouth lead)
    peak_r: float
    z_score: float
    confident: bool


def estimate_offset(audio: np.ndarray, mouth: np.ndarray, valid: np.ndarray, lead_s: float, max_s: float,
                    rate: int = SAMPLE_RATE, fps: float = FPS, fine_hz: int = 300,
                    min_r: float = 0.2, min_z: float = 4.0) -> OffsetEstimate:
    """Cross-correlate the audio energy with mouth opening; the mouth leads the sound by `lead_s`.

    If the placed audio is late by e, mouth(t) matches energy(t + lead + e): the best lag minus the lead is e.
    Both signals are compared as rates of change (mouth opening against speech-band energy onsets):
    levels alone correlate at one syllable's distance almost as well as at the true lag.
    """
    import soxr

    from dataset.filters import bandpass_zero_phase, savgol

    if rate % (3 * fine_hz) == 0 and rate // 3 > 2 * 3000 * 1.2:
        # the 300-3000 Hz band needs a third of 44.1 kHz: filter a third of the samples (the costliest step)
        audio, rate = soxr.resample(audio.astype(np.float32), rate, rate // 3, quality="MQ"), rate // 3
    hop = rate // fine_hz
    band = bandpass_zero_phase(audio, 300, 3000, rate, order=4).astype(np.float64)
    t_grid = np.arange(len(mouth)) / fps
    env = energy_envelope(band, hop)
    t_fine = np.arange(len(env)) / fine_hz
    m = np.interp(t_fine, t_grid, mouth)
    ok = np.interp(t_fine, t_grid, valid.astype(float)) > 0.99
    win = int(0.05 * fine_hz) | 1
    env = savgol(env, win, 2, deriv=1)
    m = savgol(m, win, 2, deriv=1)
    max_lag = int(max_s * fine_hz)
    lags = np.arange(-max_lag, max_lag + 1)
    r = np.full(len(lags), np.nan)
    for i, lag in enumerate(lags):
        if lag >= 0:
            a, b, w = m[: len(m) - lag], env[lag:], ok[: len(m) - lag]
        else:
            a, b, w = m[-lag:], env[: len(env) + lag], ok[-lag:]
        n = min(len(a), len(b))
        a, b, w = a[:n], b[:n], w[:n]
        if w.sum() < fine_hz * 3:
            continue
        a, b = a[w], b[w]
        sa, sb = a.std(), b.std()
        if sa > FLAT and sb > FLAT:
            r[i] = float(((a - a.mean()) * (b - b.mean())).mean() / (sa * sb))
    if np.all(np.isnan(r)):
        return OffsetEstimate(0.0, 0.0, 0.0, False)
    best = int(np.nanargmax(r))
    peak = float(r[best])
    # sub-sample refinement on the parabola through the peak and its neighbours
    shift = 0.0
    if 0 < best < len(r) - 1 and not np.isnan(r[best - 1]) and not np.isnan(r[best + 1]):
        den = r[best - 1] - 2 * r[best] + r[best + 1]
        shift = 0.5 * (r[best - 1] - r[best + 1]) / den if den != 0 else 0.0
    lag_s = (lags[best] + shift) / fine_hz
    far = np.abs(lags - lags[best]) > fine_hz * 0.1
    spread = np.nanstd(r[far]) if np.any(far & ~np.isnan(r)) else 1.0
    z = float((peak - np.nanmean(r[far])) / spread) if spread > 0 else 0.0
    return OffsetEstimate(float(lag_s - lead_s), peak, z, bool(peak >= min_r and z >= min_z))


def place_audio(audio: np.ndarray, rate_true: float, first_sample_time: float, grid_t0: float, n_frames: int) -> np.ndarray:
    """Mono audio at 44.1 kHz on the grid: sample n is capture time grid_t0 + n / 44100, zeros where none was recorded."""
    import soxr

    x = soxr.resample(audio.astype(np.float32), rate_true, SAMPLE_RATE, quality="HQ")
    return shift_samples(x, first_sample_time - grid_t0, n_frames * SAMPLES_PER_FRAME)


def shift_samples(x: np.ndarray, start_s: float, length: int) -> np.ndarray:
    """Audio whose first sample sits `start_s` seconds after the grid start, cut or padded to `length` samples."""
    out = np.zeros(length, np.float32)
    at = int(round(start_s * SAMPLE_RATE))
    src_lo = max(0, -at)
    dst_lo = max(0, at)
    n = min(len(x) - src_lo, length - dst_lo)
    if n > 0:
        out[dst_lo:dst_lo + n] = x[src_lo:src_lo + n]
    return out
