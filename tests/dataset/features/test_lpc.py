"""FACEGOOD-style LPC features: sub-frame layout, autocorrelation, Levinson-Durbin against an independent solver."""

from __future__ import annotations

import numpy as np
import scipy.signal
from scipy.linalg import solve_toeplitz

from dataset.features.lpc import LPC_DIM, ORDER, WHITE_NOISE, autocorrelation, levinson, lpc_frames, subframes


def test_sub_frames_start_at_the_rounded_quarter_frame_positions_with_zeros_beyond_the_take():
    audio = np.arange(1, 2941, dtype=np.float32)  # two video frames; sample t holds t + 1
    frames = subframes(audio, 2)
    starts = np.rint(367.5 * np.arange(8) - 183.75).astype(int)
    assert frames.shape == (8, 735) and starts.tolist() == [-184, 184, 551, 919, 1286, 1654, 2021, 2389]
    for j, s in enumerate(starts):
        want = np.array([t + 1 if 0 <= t < 2940 else 0 for t in range(s, s + 735)], np.float32)
        assert np.array_equal(frames[j], want)


def test_autocorrelation_equals_the_direct_sums():
    x = np.random.default_rng(0).normal(0, 1, (5, 735))
    direct = np.stack([(x[:, : 735 - lag] * x[:, lag:]).sum(axis=1) for lag in range(ORDER + 1)], axis=1)
    assert np.allclose(autocorrelation(x), direct, rtol=1e-10, atol=1e-9)


def test_levinson_matches_scipy_toeplitz_solve_on_real_speech(shared):
    from dataset.audio import read_mono
    import soxr

    audio, rate = read_mono(shared / "data" / "facegood-1114" / "wav" / "1114_2_01.wav")
    y = soxr.resample(audio[: rate * 20], rate, 44100).astype(np.float32)  # 20 s of the actress's speech
    r = autocorrelation(subframes(y, len(y) // 1470) * np.hanning(735))
    r[:, 0] *= 1 + WHITE_NOISE
    rows = np.flatnonzero(r[:, 0] > 1e-6)[::20]  # sub-frames with sound
    ref = np.stack([solve_toeplitz(r[i, :ORDER], -r[i, 1:]) for i in rows])
    got = levinson(r[rows])
    assert len(rows) > 50 and np.abs(got - ref).max() < 1e-8  # measured: 1e-11
    assert 1.0 < np.abs(got).max() < 10.0  # well-conditioned (without the white-noise floor: up to 4,500)


def test_an_ar2_source_gives_back_its_two_coefficients_and_near_zero_beyond():
    e = np.random.default_rng(0).normal(0, 0.1, 1470 * 40)
    x = scipy.signal.lfilter([1.0], [1.0, -1.6, 0.8], e).astype(np.float32)  # A(z) = 1 - 1.6 z^-1 + 0.8 z^-2
    coeffs = lpc_frames(x, 40).reshape(-1, ORDER)[8:-8]  # away from the take's zero-padded ends
    med = np.median(coeffs, axis=0)
    assert abs(med[0] + 1.6) < 0.03 and abs(med[1] - 0.8) < 0.04  # measured: -1.590, 0.779
    assert np.abs(med[2:]).max() < 0.05  # measured: 0.026


def test_each_frame_holds_four_sub_frames_of_32_and_silence_or_a_constant_stay_finite():
    assert lpc_frames(np.zeros(1470 * 10, np.float32), 10).tolist() == np.zeros((10, LPC_DIM)).tolist()
    const = lpc_frames(np.full(1470 * 10, 0.5, np.float32), 10)
    assert const.shape == (10, LPC_DIM) and const.dtype == np.float32 and np.isfinite(const).all()
    assert np.abs(const).max() > 0.5  # a constant is predictable: not the silent zeros
    short = lpc_frames(np.full(1000, 0.5, np.float32), 3)  # audio shorter than its frames: zeros after it
    assert short.shape == (3, LPC_DIM) and np.isfinite(short).all() and not short[2].any()
