"""Audio file reading and writing for the dataset stages (any rate, channel count and sample format)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from capture.wav import AudioError, read

__all__ = ["AudioError", "read_mono", "write_pcm16"]


def read_mono(path: Path) -> tuple[np.ndarray, int]:
    """float32 mono samples (channels averaged) and the sample rate."""
    data, rate = read(path)
    return data.mean(axis=1), rate


def write_pcm16(path: Path, audio: np.ndarray, rate: int) -> None:
    """Mono 16-bit PCM WAV."""
    import soundfile as sf

    sf.write(str(path), np.clip(audio, -1, 1), rate, subtype="PCM_16")
