"""What each network kind reads, in one place: the MFCC column and the profile's window, or FACEGOOD's LPC column
and its fixed window, with the profile's window_future after the frame in either. Training, evaluation, the CV folds,
inference and export all ask here."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dag.errors import InputError
from dataset.features.mfcc import FeatureParams, mfcc, window_reach
from dataset.features.lpc import WINDOW_FRAMES, lpc_frames
from dataset.shards.loader import TakeArrays


@dataclass(frozen=True)
class Source:
    """A kind's input: the shard column it reads and its window in video frames (None: the profile's `window`)."""

    column: str
    window: int | None


SOURCES = {"facegood": Source("lpc", WINDOW_FRAMES)}  # every other network kind: Source("mfcc", None)
MFCC = Source("mfcc", None)


class MissingInput(InputError):
    """A model kind's input column is not in the shards."""


class WindowError(InputError):
    """A window_future that the kind's window cannot hold."""


def source(kind: str) -> Source:
    """The input a model kind reads."""
    return SOURCES.get(kind, MFCC)


def window(kind: str, configured: int) -> int:
    """The window (video frames) a kind's network reads: its own fixed one, else the configured one."""
    return source(kind).window or configured


def reach(kind: str, window: int, frames: int | None) -> tuple[int, int]:
    """(frames before, frames after) the frame in a kind's window of `window` frames with `frames` of future (None:
    centred); WindowError in one line naming window_future when the window cannot hold it."""
    try:
        return window_reach(window, frames)
    except ValueError as exc:
        own = f" ({kind}'s own window)" if source(kind).window else ""
        raise WindowError(f"{exc}{own}") from None


def inputs(takes: list[TakeArrays], kind: str, where: str = "the shards") -> list[TakeArrays]:
    """The takes with `features` set to what `kind` reads (the same takes for MFCC kinds); MissingInput names the
    shards and the param when the column is absent."""
    if source(kind).column == "mfcc":
        return takes
    missing = [t.take for t in takes if t.lpc is None]
    if missing:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise MissingInput(f"{where}: no lpc column in take {missing[0]}{more}, which a {kind} model reads; "
                           f"set features.lpc: true in params.yaml and rerun features")
    return [t if t.features is t.lpc else replace(t, features=t.lpc, padded=None) for t in takes]


def from_audio(kind: str, audio: np.ndarray, n_frames: int, params: FeatureParams) -> np.ndarray:
    """(n_frames, dim) input features of a kind from 44.1 kHz mono audio, as the features stage computes them."""
    return lpc_frames(audio, n_frames) if source(kind).column == "lpc" else mfcc(audio, n_frames, params)
