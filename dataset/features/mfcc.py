"""MFCC features, one vectorised pass over a whole take: one feature frame per video frame.

Definition (librosa's, checked against librosa in the tests): frame k is the Hann-windowed 2940
samples [1470 (k-1), 1470 (k+1)) (two video frames, 2x overlap, as the paper describes), an n_fft-point
power spectrum, a Slaney mel filterbank with Slaney area normalisation, dB (10 log10, floor 1e-10), an
orthonormal DCT-II, then deltas and delta-deltas (Savitzky-Golay, width 9, as librosa.feature.delta).
The paper's "K = 39 MFCCs" is read as 13 coefficients + deltas + delta-deltas (the usual 39); `n_mfcc`
and `deltas` are params. librosa's default top_db=80 clipping is off (`top_db: null`): it depends on
the loudest frame of the whole file, which a streaming model cannot know.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from dataset.rates import SAMPLE_RATE, SAMPLES_PER_FRAME


@dataclass(frozen=True)
class FeatureParams:
    """params.yaml `features:`."""

    n_mfcc: int = 13
    deltas: int = 2  # 0: coefficients only; 1: + deltas; 2: + delta-deltas
    n_mels: int = 40
    n_fft: int = 4096
    win_length: int = 2 * SAMPLES_PER_FRAME
    hop_length: int = SAMPLES_PER_FRAME
    fmin: float = 0.0
    fmax: float | None = None
    top_db: float | None = None
    delta_width: int = 9
    window_frames: int = 64  # the network's input: 64 feature frames, about 2.13 s centred on the frame
    lpc: bool = True  # also FACEGOOD-style LPC features (dataset/features/lpc.py), the input of `facegood` models

    @property
    def dim(self) -> int:
        """Features per frame (39 by default)."""
        return self.n_mfcc * (1 + self.deltas)


def _hz_to_mel(f: np.ndarray) -> np.ndarray:
    f = np.asarray(f, dtype=np.float64)
    f_sp, min_log_hz = 200.0 / 3, 1000.0
    min_log_mel, logstep = min_log_hz / f_sp, np.log(6.4) / 27.0
    return np.where(f >= min_log_hz, min_log_mel + np.log(np.maximum(f, 1e-12) / min_log_hz) / logstep, f / f_sp)


def _mel_to_hz(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    f_sp, min_log_hz = 200.0 / 3, 1000.0
    min_log_mel, logstep = min_log_hz / f_sp, np.log(6.4) / 27.0
    return np.where(m >= min_log_mel, min_log_hz * np.exp(logstep * (m - min_log_mel)), f_sp * m)


@lru_cache(maxsize=8)
def mel_filterbank(sr: int, n_fft: int, n_mels: int, fmin: float, fmax: float | None) -> np.ndarray:
    """(n_mels, 1 + n_fft/2) Slaney-scale triangular filters with Slaney normalisation."""
    fmax = sr / 2 if fmax is None else fmax
    fft_f = np.fft.rfftfreq(n_fft, 1.0 / sr)
    mel_f = _mel_to_hz(np.linspace(_hz_to_mel(fmin), _hz_to_mel(fmax), n_mels + 2))
    fdiff = np.diff(mel_f)
    ramps = mel_f[:, None] - fft_f[None, :]
    lower = -ramps[:-2] / fdiff[:-1, None]
    upper = ramps[2:] / fdiff[1:, None]
    weights = np.maximum(0, np.minimum(lower, upper))
    weights *= (2.0 / (mel_f[2:] - mel_f[:-2]))[:, None]
    return weights


@lru_cache(maxsize=8)
def _window(win_length: int, n_fft: int) -> np.ndarray:
    n = np.arange(win_length)
    w = 0.5 - 0.5 * np.cos(2 * np.pi * n / win_length)  # periodic Hann, as scipy's get_window
    lpad = (n_fft - win_length) // 2
    return np.pad(w, (lpad, n_fft - win_length - lpad))


FFT_BLOCK = 64  # frames per FFT batch: a block's spectra (0.5 MB) stay in cache (64: fastest of 32-2048 here)


@lru_cache(maxsize=8)
def _filter_spans(sr: int, n_fft: int, n_mels: int, fmin: float, fmax: float | None) -> tuple[np.ndarray, tuple]:
    """The filterbank as float32 (bins, mels) and each filter's nonzero bins [lo, hi): a filter spans a few bins."""
    fb = mel_filterbank(sr, n_fft, n_mels, fmin, fmax).T.astype(np.float32)
    spans = []
    for j in range(n_mels):
        nz = np.flatnonzero(fb[:, j])
        spans.append((int(nz[0]), int(nz[-1]) + 1) if len(nz) else (0, 0))
    return fb, tuple(spans)


def mel_power(audio: np.ndarray, n_frames: int, p: FeatureParams = FeatureParams(), sr: int = SAMPLE_RATE) -> np.ndarray:
    """(n_frames, n_mels) mel power of a take, float64 (the audio zero-padded by n_fft/2 at the start, as librosa's
    centred frames)."""
    y = np.asarray(audio, dtype=np.float32)
    pad = p.n_fft // 2
    yp = np.zeros(len(y) + 2 * pad + p.n_fft, np.float32)
    yp[pad: pad + len(y)] = y
    return framed_mel_power(yp, n_frames, p, sr)


def framed_mel_power(yp: np.ndarray, n_frames: int, p: FeatureParams = FeatureParams(), sr: int = SAMPLE_RATE) -> np.ndarray:
    """Mel power of frames i = yp[i hop, i hop + n_fft), float64: spectra in float32 blocks that stay in cache, each
    mel filter applied to its own bins only (about 5x faster than float64 and a dense filterbank; MFCCs within
    1e-4 of librosa's)."""
    from scipy.fft import rfft

    frames = np.lib.stride_tricks.sliding_window_view(yp, p.n_fft)[: n_frames * p.hop_length: p.hop_length]
    window = _window(p.win_length, p.n_fft).astype(np.float32)
    fb, spans = _filter_spans(sr, p.n_fft, p.n_mels, p.fmin, p.fmax)
    mel = np.empty((n_frames, p.n_mels))
    block = FFT_BLOCK
    for lo in range(0, n_frames, block):
        spec = rfft(frames[lo:lo + block] * window, axis=1)
        power = spec.real ** 2 + spec.imag ** 2
        for j, (a, b) in enumerate(spans):
            mel[lo:lo + block, j] = power[:, a:b] @ fb[a:b, j]
    return mel


def cepstra(mel: np.ndarray, p: FeatureParams = FeatureParams()) -> np.ndarray:
    """The n_mfcc coefficients of each frame (dB, orthonormal DCT-II), float64; each frame on its own unless top_db."""
    from scipy.fft import dct

    db = 10.0 * np.log10(np.maximum(mel, 1e-10))
    if p.top_db is not None:
        db = np.maximum(db, db.max() - p.top_db)
    return dct(db, type=2, norm="ortho", axis=1)[:, : p.n_mfcc]


def with_deltas(coeffs: np.ndarray, p: FeatureParams = FeatureParams()) -> np.ndarray:
    """Coefficients, then their deltas up to order p.deltas (Savitzky-Golay over p.delta_width frames, polynomial
    fits at the two ends), float64."""
    from dataset.filters import savgol

    parts = [coeffs]
    for order in range(1, p.deltas + 1):
        if len(coeffs) >= p.delta_width:
            parts.append(savgol(coeffs, p.delta_width, polyorder=order, deriv=order, axis=0))
        else:
            parts.append(np.zeros_like(coeffs))
    return np.concatenate(parts, axis=1)


def mfcc(audio: np.ndarray, n_frames: int, p: FeatureParams = FeatureParams(), sr: int = SAMPLE_RATE,
         dtype=np.float32) -> np.ndarray:
    """(n_frames, p.dim) features of a whole take's 44.1 kHz mono audio."""
    return with_deltas(cepstra(mel_power(audio, n_frames, p, sr), p), p).astype(dtype)


def window_reach(window: int, future: int | None = None) -> tuple[int, int]:
    """(frames before, frames after) a frame in its window of `window` frames with `future` of them after it (None:
    centred, the paper's: window // 2 before); ValueError naming window_future when it does not fit the window."""
    if future is None:
        return window // 2, window - window // 2 - 1
    if isinstance(future, bool) or not isinstance(future, int) or not 0 <= future < window:
        raise ValueError(f"window_future {future!r}: a window of {window} frames holds 0 to {window - 1} frames after "
                         f"its own (null: centred, {window - window // 2 - 1})")
    return window - 1 - future, future


def pad_for_windows(features: np.ndarray, window: int = 64, future: int | None = None) -> np.ndarray:
    """A take's features with its edge frames repeated, so that the window of frame k is rows [k, k + window): the
    take's rows [k - (window - 1 - future), k + future] (centred when `future` is None)."""
    past, ahead = window_reach(window, future)
    return np.pad(features, ((past, ahead), (0, 0)), mode="edge")


def windows(features: np.ndarray, p: FeatureParams = FeatureParams(), future: int | None = None) -> np.ndarray:
    """(n_frames, window_frames, dim) zero-copy view: each frame's window with `future` frames after it (None:
    centred), edges padded by repetition."""
    padded = pad_for_windows(features, p.window_frames, future)
    return np.lib.stride_tricks.sliding_window_view(padded, p.window_frames, axis=0).transpose(0, 2, 1)
