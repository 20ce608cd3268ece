"""Audio file reading and writing for the dataset stages (any rate, channel count and sample format)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from capture import wav
from capture.wav import AudioError

__all__ = ["AudioError", "read_mono", "write_pcm16"]


def read_mono(path: Path, max_seconds: float | None = None) -> tuple[np.ndarray, int]:
    """float32 mono samples (channels averaged block by block) and the sample rate; AudioError past `max_seconds`."""
    return wav.read_mono(path, max_seconds)


def write_pcm16(path: Path, audio: np.ndarray, rate: int) -> None:
    """Mono 16-bit PCM WAV."""
    import soundfile as sf

    sf.write(str(path), np.clip(audio, -1, 1), rate, subtype="PCM_16")
