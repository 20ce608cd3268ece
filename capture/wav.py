"""PCM WAV reading and writing (16-bit integer, any channel count) with the standard library."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np


def write(path: Path, audio: np.ndarray, rate: int) -> None:
    """Write int16 samples, shape (n,) or (n, channels)."""
    data = np.asarray(audio, dtype=np.int16)
    chans = 1 if data.ndim == 1 else data.shape[1]
    with wave.open(str(path), "wb") as w:
        w.setnchannels(chans)
        w.setsampwidth(2)
        w.setframerate(int(rate))
        w.writeframes(data.astype("<i2").tobytes())


def read(path: Path) -> tuple[np.ndarray, int]:
    """Samples as float32 in [-1, 1), shape (n, channels), and the rate (PCM 8/16/24/32-bit)."""
    with wave.open(str(path), "rb") as w:
        chans, width, rate, n = w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()
        raw = w.readframes(n)
    if width == 1:
        x = (np.frombuffer(raw, np.uint8).astype(np.float32) - 128) / 128
    elif width == 2:
        x = np.frombuffer(raw, "<i2").astype(np.float32) / 32768
    elif width == 3:
        b = np.frombuffer(raw, np.uint8).reshape(-1, 3)
        v = (b[:, 0].astype(np.int32) | (b[:, 1].astype(np.int32) << 8) | (b[:, 2].astype(np.int32) << 16))
        v = np.where(v >= 1 << 23, v - (1 << 24), v)
        x = v.astype(np.float32) / (1 << 23)
    elif width == 4:
        x = np.frombuffer(raw, "<i4").astype(np.float32) / (1 << 31)
    else:
        raise ValueError(f"{path}: unsupported sample width {width} bytes")
    return x.reshape(-1, chans), rate
