"""Audio files of a take: 16-bit PCM WAV writing (also as it is recorded), and reading any format."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np

from dag.errors import InputError


def write(path: Path, audio: np.ndarray, rate: int) -> None:
    """Write int16 samples, shape (n,) or (n, channels)."""
    data = np.asarray(audio, dtype=np.int16)
    chans = 1 if data.ndim == 1 else data.shape[1]
    with wave.open(str(path), "wb") as w:
        w.setnchannels(chans)
        w.setsampwidth(2)
        w.setframerate(int(rate))
        w.writeframes(data.astype("<i2").tobytes())


class AudioError(InputError):
    """An unreadable audio file; the message names it."""


def read(path: Path) -> tuple[np.ndarray, int]:
    """Samples as float32 in [-1, 1), shape (n, channels), and the rate, from any format libsndfile reads."""
    import soundfile as sf

    try:
        data, rate = sf.read(str(path), dtype="float32", always_2d=True)
    except (RuntimeError, sf.LibsndfileError) as exc:
        raise AudioError(f"{path}: not a readable audio file ({exc})") from None
    if len(data) == 0:
        raise AudioError(f"{path}: no audio samples")
    return data, int(rate)


class GrowingWav:
    """A 16-bit PCM WAV written as it is recorded; sizes in the header are patched on close or by `repair`."""

    def __init__(self, path: Path, rate: int, channels: int = 1) -> None:
        import os

        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.write(self.fd, _header(rate, channels, 0))
        self.rate, self.channels, self.samples = rate, channels, 0

    def append(self, block: np.ndarray) -> None:
        """Add int16 samples (n,) or (n, channels) with one write."""
        import os

        data = np.ascontiguousarray(block, dtype="<i2")
        os.write(self.fd, data.tobytes())
        self.samples += len(data)

    def close(self) -> None:
        """Patch the header sizes and close."""
        import os

        os.close(self.fd)
        repair(self.path)


def _header(rate: int, channels: int, data_bytes: int) -> bytes:
    import struct

    block = 2 * channels
    return (b"RIFF" + struct.pack("<I", 36 + data_bytes) + b"WAVEfmt " +
            struct.pack("<IHHIIHH", 16, 1, channels, rate, rate * block, block, 16) +
            b"data" + struct.pack("<I", data_bytes))


def check_repairable(path: Path) -> bytes:
    """The 44-byte header of a WAV written by GrowingWav; AudioError for any other file (nothing is changed)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(44)
    except OSError as exc:
        raise AudioError(f"{path}: cannot be read ({exc.strerror})") from None
    if len(head) < 44 or head[:4] != b"RIFF" or head[8:16] != b"WAVEfmt " or head[36:40] != b"data" \
            or head[20:22] != b"\x01\x00" or head[34:36] != b"\x10\x00" or head[22:24] == b"\x00\x00":
        raise AudioError(f"{path}: not a WAV written by a2f's recorder (its header is not the recorder's 16-bit PCM)")
    return head


def repair(path: Path) -> int:
    """Fix the RIFF and data sizes of a 16-bit WAV cut short by a crash; returns its sample frames."""
    import struct

    head = check_repairable(path)
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        channels = struct.unpack("<H", head[22:24])[0]
        data = (size - 44) - (size - 44) % (2 * channels)
        fh.seek(4)
        fh.write(struct.pack("<I", 36 + data))
        fh.seek(40)
        fh.write(struct.pack("<I", data))
        fh.truncate(44 + data)
    return data // (2 * channels)
