"""Signal filters the ingest stages need, in numpy and scipy.fft alone: Savitzky-Golay derivatives and a zero-phase
Butterworth band-pass.

Why not scipy.signal: importing it costs 0.9 s per worker process (it pulls in scipy.stats, optimize and
interpolate), which was most of the ingest's fixed start-up and made small archives cost 40 % more per hour than
large ones. The Savitzky-Golay filter equals scipy.signal.savgol_filter within 1e-12, the band-pass sosfiltfilt
within 1e-5 of the peak away from the ends (tests/dataset/test_filters.py)."""

from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np


@lru_cache(maxsize=32)
def _savgol_weights(window: int, polyorder: int, deriv: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights of the centre value and of the first and last `window // 2` values of a Savitzky-Golay filter."""
    half = window // 2
    t = np.arange(window, dtype=np.float64)
    fit = np.linalg.pinv(t[:, None] ** np.arange(polyorder + 1))  # (polyorder + 1, window): samples -> coefficients
    powers = np.arange(polyorder + 1)
    scale = np.array([factorial(j) / factorial(j - deriv) if j >= deriv else 0.0 for j in powers])
    at = t[:, None] ** np.maximum(powers - deriv, 0) * scale  # d^deriv t^j at each t
    rows = at @ fit  # (window, window): row i, the fitted polynomial's derivative at sample i of the window
    return rows[half], rows[:half], rows[window - half:]


def savgol(x: np.ndarray, window: int, polyorder: int, deriv: int = 0, axis: int = 0) -> np.ndarray:
    """Savitzky-Golay smoothing or derivative along `axis` (float64), each end fitted by one polynomial over the first
    or last `window` samples (scipy.signal.savgol_filter's mode="interp"); `window` odd, at most len(x)."""
    if window % 2 != 1 or not polyorder < window <= x.shape[axis]:
        raise ValueError(f"savgol: window {window} must be odd, above polyorder {polyorder}, at most {x.shape[axis]}")
    centre, head, tail = _savgol_weights(window, polyorder, deriv)
    y = np.moveaxis(np.asarray(x, dtype=np.float64), axis, 0)
    out = np.empty_like(y)
    half = window // 2
    views = np.lib.stride_tricks.sliding_window_view(y, window, axis=0)  # (n - window + 1, ..., window)
    out[half: len(y) - half] = views @ centre
    out[:half] = np.tensordot(head, y[:window], axes=(1, 0))
    out[len(y) - half:] = np.tensordot(tail, y[len(y) - window:], axes=(1, 0))
    return np.moveaxis(out, 0, axis)


def bandpass_zero_phase(x: np.ndarray, low_hz: float, high_hz: float, rate: float, order: int = 4) -> np.ndarray:
    """`x` through an order-`order` digital Butterworth band-pass forwards and backwards (the magnitude response of
    scipy's butter + sosfiltfilt, |H|^2, no phase shift) in float32, applied in the frequency domain over zero
    padding: equal to sosfiltfilt's away from the ends (within 1e-5 of the signal's peak), with no start-up transient
    at the ends."""
    from scipy.fft import irfft, next_fast_len, rfft

    pad = int(0.05 * rate)  # the filter's response has died away well within 50 ms at 300 Hz and above
    n = next_fast_len(len(x) + 2 * pad, real=True)
    f = np.fft.rfftfreq(n, 1.0 / rate).astype(np.float32)
    w = np.tan(np.float32(np.pi / rate) * np.minimum(f, np.float32(rate / 2 * 0.999999)))  # the bilinear warp
    w1, w2 = np.tan(np.pi * low_hz / rate), np.tan(np.pi * high_hz / rate)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        q = (w * w - np.float32(w1 * w2)) / (np.float32(w2 - w1) * w)  # the low-pass prototype's frequency
        q2 = q * q
        q2n = q2.copy()
        for _ in range(order - 1):
            q2n *= q2
        gain = 1.0 / (1.0 + q2n)
    gain[0] = 0.0
    spectrum = rfft(np.pad(np.asarray(x, dtype=np.float32), (pad, n - len(x) - pad)))
    spectrum *= np.nan_to_num(gain, nan=0.0)
    return irfft(spectrum, n)[pad: pad + len(x)]
