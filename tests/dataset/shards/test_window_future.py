"""Windows with a chosen future (the training profile's window_future): frame k's window is the take's rows
[k - (W - 1 - f), k + f], edges repeated, wherever a window is cut (features, the loader, its take cache)."""

from __future__ import annotations

import numpy as np
import pytest

from dataset.features.mfcc import FeatureParams, pad_for_windows, window_reach, windows
from dataset.shards.loader import CACHE_WINDOW, ContiguousRuns, FrameWindows, TakeArrays


def take(n: int = 50, dim: int = 3, padded: bool = False) -> TakeArrays:
    """A take of distinct feature rows (row k holds k), optionally with its features padded as the take cache pads."""
    feats = (np.arange(n * dim, dtype=np.float32).reshape(n, dim))
    t = TakeArrays("S/t", "S", feats, np.zeros((n, 2), np.float32), np.ones((n, 2), bool), np.ones(n, bool))
    if padded:
        t.padded = pad_for_windows(feats, CACHE_WINDOW)
        t.features = t.padded[CACHE_WINDOW // 2: CACHE_WINDOW // 2 + n]
    return t


def direct(feats: np.ndarray, k: int, window: int, future: int) -> np.ndarray:
    """Rows [k - (window - 1 - future), k + future] of the take, the take's first and last rows standing beyond it."""
    return feats[np.clip(np.arange(k - (window - 1 - future), k + future + 1), 0, len(feats) - 1)]


@pytest.mark.parametrize("window,future", [(64, 31), (64, 8), (64, 2), (64, 0), (16, 15), (16, 0), (5, 4)])
def test_window_of_frame_k_is_the_direct_slice(window, future):
    t = take()
    w = windows(t.features, FeatureParams(window_frames=window), future)
    assert w.shape == (50, window, 3)
    assert all(np.array_equal(w[k], direct(t.features, k, window, future)) for k in range(50))
    assert all(np.array_equal(w[k][window - 1 - future], t.features[k]) for k in range(50))  # its own row


def test_no_future_is_the_centred_window_as_before():
    feats = take().features
    for window in (64, 16, 7):
        half = window // 2
        before = np.pad(feats, ((half, window - half - 1), (0, 0)), mode="edge")  # the padding before window_future
        assert np.array_equal(pad_for_windows(feats, window), before)
        assert np.array_equal(pad_for_windows(feats, window, window - half - 1), before)
    assert window_reach(64) == (32, 31) and window_reach(16) == (8, 7)


@pytest.mark.parametrize("future", [-1, 16, 2.0, True])
def test_a_future_the_window_cannot_hold_is_refused_naming_the_param(future):
    with pytest.raises(ValueError, match=r"^window_future .*: a window of 16 frames holds 0 to 15 frames after its own"):
        window_reach(16, future)


@pytest.mark.parametrize("window,future", [(64, None), (64, 0), (16, 8), (16, None), (70, 3)])
def test_loader_cuts_the_same_windows_from_the_take_cache_as_from_the_features(window, future):
    plain, cached = take(), take(padded=True)
    a = FrameWindows([plain], window=window, future=future)
    b = FrameWindows([cached], window=window, future=future)
    x, _, _ = a.__getitems__(list(range(50)))
    y, _, _ = b.__getitems__(list(range(50)))
    want = np.stack([direct(plain.features, k, window, window_reach(window, future)[1]) for k in range(50)])
    assert np.array_equal(x.numpy(), want) and np.array_equal(y.numpy(), want)
    within = window_reach(window, future)[0] <= CACHE_WINDOW // 2 and window_reach(window, future)[1] < CACHE_WINDOW // 2
    assert np.shares_memory(cached.padded_for(window, future), cached.padded) == within  # a view of the cache when it fits


def test_contiguous_runs_hold_the_future_windows():
    t = take()
    runs = ContiguousRuns([t], run_length=10, window=16, shuffle=False, future=0)
    first = next(iter(runs))[0].numpy()  # the run of frames 0-9
    assert np.array_equal(first, np.stack([direct(t.features, k, 16, 0) for k in range(10)]))
