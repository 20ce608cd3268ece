"""MFCC features match librosa's definition; windows are centred views that never leave their take."""

from __future__ import annotations

import numpy as np
import pytest

from dataset.features.mfcc import FeatureParams, mfcc, windows


@pytest.fixture(scope="module")
def speech():
    from capture.sim.speech import Espeak, Voice

    utt = Espeak().synth("A quick test of the feature extractor, with several words.", Voice("en-us+f3"))
    import soxr

    y = soxr.resample(utt.audio.astype(np.float64) / 32768, utt.rate, 44100)
    return y[: len(y) // 1470 * 1470]


def test_matches_librosa_within_1e_4(speech):
    librosa = pytest.importorskip("librosa")
    k = len(speech) // 1470
    ours = mfcc(speech, k, dtype=np.float64)
    mel = librosa.feature.melspectrogram(y=speech, sr=44100, n_fft=4096, hop_length=1470, win_length=2940,
                                         window="hann", center=True, pad_mode="constant", power=2.0, n_mels=40,
                                         htk=False, norm="slaney")
    m = librosa.feature.mfcc(S=librosa.power_to_db(mel, top_db=None), n_mfcc=13, dct_type=2, norm="ortho")[:, :k]
    ref = np.concatenate([m, librosa.feature.delta(m, width=9, order=1), librosa.feature.delta(m, width=9, order=2)]).T
    assert ours.shape == (k, 39)
    assert np.abs(ours - ref).max() < 1e-4


def test_frame_k_sees_two_video_frames_of_audio(speech):
    k = len(speech) // 1470
    base = mfcc(speech, k)
    changed = speech.copy()
    changed[1470 * 20: 1470 * 21] += 0.05 * np.random.default_rng(0).normal(size=1470)
    diff = np.abs(mfcc(changed, k)[:, :13] - base[:, :13]).max(axis=1)
    assert set(np.flatnonzero(diff > 1e-3)) == {20, 21}  # frames 20 and 21 overlap samples of video frame 20


def test_windows_are_centred_zero_copy_views():
    feats = np.arange(100 * 39, dtype=np.float32).reshape(100, 39)
    w = windows(feats, FeatureParams())
    assert w.shape == (100, 64, 39)
    assert np.shares_memory(w[0], w[1]) and not np.shares_memory(w, feats)  # overlapping views of one padded copy
    root = w
    while root.base is not None:
        root = root.base
    assert root.nbytes == (100 + 63) * 39 * 4  # that copy is the padded take, not 100 windows of 64 frames
    assert np.array_equal(w[50], feats[18:82])  # 32 before, 31 after
    assert np.array_equal(w[0, :32], np.repeat(feats[:1], 32, axis=0))  # edge frames repeated
