"""Audio file reading and writing for the dataset stages (any rate, channel count and sample format)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class AudioError(ValueError):
    """An unreadable audio file; the message names it."""

    user_facing = True


def read_mono(path: Path) -> tuple[np.ndarray, int]:
    """float32 mono samples (channels averaged) and the sample rate."""
    import soundfile as sf

    try:
        data, rate = sf.read(str(path), dtype="float32", always_2d=True)
    except (RuntimeError, sf.LibsndfileError) as exc:
        raise AudioError(f"{path}: not a readable audio file ({exc})") from None
    if len(data) == 0:
        raise AudioError(f"{path}: no audio samples")
    return data.mean(axis=1), int(rate)


def write_pcm16(path: Path, audio: np.ndarray, rate: int) -> None:
    """Mono 16-bit PCM WAV."""
    import soundfile as sf

    sf.write(str(path), np.clip(audio, -1, 1), rate, subtype="PCM_16")
