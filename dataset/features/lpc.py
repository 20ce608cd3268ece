"""LPC features, FACEGOOD-style: per video frame, 4 Hann-windowed audio sub-frames of 32 autocorrelation LPC coefficients.

After FACEGOOD's Audio2Face (github.com/FACEGOOD/FACEGOOD-Audio2Face, MIT; `code/train/step1_LPC.py` and its
LPC library), itself after Karras et al. 2017 ("Audio-driven facial animation by joint end-to-end learning of pose
and emotion"): each network input is a 520 ms chunk cut into 64 frames of 32 LPC coefficients (2x overlap, Hann).

Layout here: sub-frame j (4 per 1470-sample video frame, so video frame k owns sub-frames 4k .. 4k + 3) is the
735 samples starting at rint(367.5 j - 183.75), i.e. centred within a quarter of a sample of its hop cell
[367.5 j, 367.5 (j + 1)); the starts alternate hops of 368 and 367 samples (even j: 735 m - 184, odd j: 735 m + 184).
Samples before the take's first or after its last are zeros. Each sub-frame is multiplied by a symmetric Hann
window (numpy's `hanning`, as FACEGOOD), its autocorrelation r[0..32] taken, and the Levinson-Durbin recursion
solves for the prediction-error filter A(z) = 1 + a_1 z^-1 + ... + a_32 z^-32; the features are a_1 .. a_32
(the constant 1 is left out). A frame's 128 values are its 4 sub-frames' 32 coefficients, sub-frame by sub-frame,
so a window of 16 video frames reshapes to FACEGOOD's 64 x 32 (533 ms; FACEGOOD: 520 ms).

Deviations from FACEGOOD, and why: the audio stays at 44.1 kHz (FACEGOOD: 16 kHz, 256-sample frames of 16 ms; here
735 samples, 16.7 ms), so that the sub-frames tile the video frames exactly and no resampler enters the features;
32 poles then model 22 kHz of bandwidth rather than 8. Speech leaves much of that band near-empty, and the
normal equations are then singular to float64 (median condition number 3e15 over sub-frames of FACEGOOD's take
1114_2_01, coefficients up to 4,500): r[0] is raised by WHITE_NOISE = 1e-4 (white-noise correction, a -40 dB
floor, as speech codecs such as G.729 do), which brings the condition to 2e5 and the coefficients under 6
(FACEGOOD's library applies none). A silent sub-frame (r[0] = 0) gives zeros; a guard stops a row's recursion
(its remaining coefficients zero) should its prediction error fall under 1e-10 of r[0].
"""

from __future__ import annotations

import numpy as np

from dataset.rates import SAMPLES_PER_FRAME

ORDER = 32  # LPC coefficients per sub-frame (FACEGOOD's)
SUBFRAMES = 4  # sub-frames per video frame: a 16-frame window holds FACEGOOD's 64
SUBFRAME_LENGTH = SAMPLES_PER_FRAME // 2  # 735 samples = 2 hops of 367.5 (2x overlap)
LPC_DIM = SUBFRAMES * ORDER  # 128 values per video frame
WINDOW_FRAMES = 16  # video frames per network input: 64 sub-frames, 533 ms
STOP = 1e-10  # relative prediction error below which the recursion stops (singular normal equations)
WHITE_NOISE = 1e-4  # r[0] is raised by this fraction (a -40 dB noise floor, G.729's 1.0001) before the recursion


def subframes(audio: np.ndarray, n_frames: int) -> np.ndarray:
    """(4 n_frames, 735) zero-copy view of the sub-frames of a take's audio (zeros beyond its ends)."""
    y = np.asarray(audio, dtype=np.float32)
    n = SUBFRAMES * n_frames
    half = SUBFRAME_LENGTH // 4 + 1  # 184: the first sub-frame starts this many samples before the take
    yp = np.zeros(half + n_frames * SAMPLES_PER_FRAME + 2 * SUBFRAME_LENGTH, np.float32)
    yp[half: half + min(len(y), n_frames * SAMPLES_PER_FRAME)] = y[: n_frames * SAMPLES_PER_FRAME]
    view = np.lib.stride_tricks.sliding_window_view(yp, SUBFRAME_LENGTH)
    out = np.empty((n, SUBFRAME_LENGTH), np.float32)
    out[0::2] = view[0: (n + 1) // 2 * SUBFRAME_LENGTH: SUBFRAME_LENGTH]  # starts 735 m - 184
    out[1::2] = view[2 * half: 2 * half + n // 2 * SUBFRAME_LENGTH: SUBFRAME_LENGTH]  # starts 735 m + 184
    return out


def autocorrelation(frames: np.ndarray, order: int = ORDER) -> np.ndarray:
    """(n, order + 1) autocorrelation r[0..order] of each row, float64 (by FFT, zero-padded against wrap-around)."""
    from scipy.fft import next_fast_len, rfft, irfft

    x = np.asarray(frames, dtype=np.float64)
    size = next_fast_len(x.shape[1] + order)
    spec = rfft(x, size, axis=1)
    r = irfft(spec.real ** 2 + spec.imag ** 2, size, axis=1)[:, : order + 1]
    return r


def levinson(r: np.ndarray, order: int = ORDER) -> np.ndarray:
    """(n, order) coefficients a_1 .. a_order of each row's prediction-error filter, batched over rows (float64).

    Rows with r[0] = 0 give zeros; a row's recursion stops once its prediction error is under STOP of r[0].
    """
    r = np.asarray(r, dtype=np.float64)
    n = len(r)
    r0 = r[:, :1]
    live = r0[:, 0] > 0
    rn = np.where(live[:, None], r / np.where(r0 > 0, r0, 1.0), 0.0)  # scale-free: r[0] = 1
    a = np.zeros((n, order + 1))
    a[:, 0] = 1.0
    err = np.ones(n)
    for i in range(1, order + 1):
        acc = rn[:, i] + (a[:, 1:i] * rn[:, i - 1:0:-1]).sum(axis=1)
        k = np.where(live, -acc / np.where(live, err, 1.0), 0.0)
        a[:, 1:i] = a[:, 1:i] + k[:, None] * a[:, i - 1:0:-1]
        a[:, i] = k
        err = err * (1.0 - k * k)
        live = live & (err > STOP)
    return a[:, 1:]


def lpc_frames(audio: np.ndarray, n_frames: int, dtype=np.float32) -> np.ndarray:
    """(n_frames, 128) LPC features of a take's 44.1 kHz mono audio: each frame's 4 sub-frames x 32 coefficients."""
    window = np.hanning(SUBFRAME_LENGTH).astype(np.float32)
    out = np.empty((SUBFRAMES * n_frames, ORDER))
    frames = subframes(audio, n_frames)
    block = 4096  # sub-frames per FFT batch: bounded memory on long takes
    for lo in range(0, len(frames), block):
        r = autocorrelation(frames[lo: lo + block] * window)
        r[:, 0] *= 1.0 + WHITE_NOISE
        out[lo: lo + block] = levinson(r)
    return out.reshape(n_frames, LPC_DIM).astype(dtype)
