"""The ingest's own filters equal scipy.signal's, and the ingest stages never import scipy.signal (0.9 s a worker)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, savgol_filter, sosfiltfilt

from dataset.filters import bandpass_zero_phase, savgol


@pytest.mark.parametrize("window,polyorder,deriv", [(9, 1, 1), (9, 2, 2), (15, 2, 1), (5, 2, 1), (9, 2, 0), (3, 1, 1)])
def test_savgol_equals_scipy_with_fitted_ends(window, polyorder, deriv):
    x = np.random.default_rng(window + deriv).standard_normal((300, 13)).cumsum(axis=0)
    for axis, data in ((0, x), (1, x.T.copy())):
        ours = savgol(data, window, polyorder, deriv, axis=axis)
        theirs = savgol_filter(data, window, polyorder, deriv=deriv, axis=axis, mode="interp")
        assert np.abs(ours - theirs).max() < 1e-9 * max(1.0, np.abs(theirs).max())


def test_savgol_refuses_a_window_longer_than_the_signal():
    with pytest.raises(ValueError, match="at most 5"):
        savgol(np.zeros(5), 9, 2, 1)


def test_bandpass_equals_butterworth_filtfilt_away_from_the_ends():
    rate = 14_700
    t = np.arange(rate * 6) / rate
    rng = np.random.default_rng(0)
    x = (np.sin(2 * np.pi * 120 * t) + np.sin(2 * np.pi * 900 * t * (1 + t / 6)) + 0.3 * rng.standard_normal(len(t)))
    ours = bandpass_zero_phase(x.astype(np.float32), 300, 3000, rate, order=4)
    theirs = sosfiltfilt(butter(4, [300, 3000], "bandpass", fs=rate, output="sos"), x)
    inner = slice(int(0.2 * rate), -int(0.2 * rate))
    assert np.abs(ours[inner] - theirs[inner]).max() < 1e-5 * np.abs(theirs).max()
    assert len(ours) == len(x)


def test_align_and_features_do_not_import_scipy_signal():
    code = ("import sys, numpy as np\n"
            "from dataset.sync import timing as sync\n"
            "from dataset.features import mfcc as features\n"
            "rng = np.random.default_rng(0)\n"
            "audio = rng.standard_normal(44100 * 8).astype(np.float32)\n"
            "mouth = rng.random(240)\n"
            "sync.estimate_offset(audio, mouth, np.ones(240, bool), 0.03, 0.3)\n"
            "features.mfcc(audio, 240)\n"
            "print('scipy.signal' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.stdout.strip() == "False"
