"""Audio files of a take: 16-bit PCM WAV writing (also as it is recorded), and reading any format."""

from __future__ import annotations

import wave
from dataclasses import dataclass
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


MAX_CHANNELS = 64  # more is not a take's audio (libsndfile itself allows 1024)
MAX_RATE = 768_000  # Hz
BLOCK_SAMPLES = 1 << 20  # samples (frames x channels) decoded at a time
INITIAL_FRAMES = 1 << 23  # frames allocated before any is decoded (190 s at 44.1 kHz); more as they arrive


@dataclass(frozen=True)
class Header:
    """What an audio file's header says: sample frames, rate and channels."""

    frames: int
    rate: int
    channels: int

    @property
    def seconds(self) -> float:
        """Length in seconds."""
        return self.frames / self.rate


def header(path: Path) -> Header:
    """The audio's header, nothing decoded; AudioError for an unreadable file, no samples, or absurd channels/rate."""
    import soundfile as sf

    try:
        info = sf.info(str(path))
    except (RuntimeError, sf.LibsndfileError) as exc:
        raise AudioError(f"{path}: not a readable audio file ({exc})") from None
    if info.frames <= 0:
        raise AudioError(f"{path}: no audio samples")
    if not 0 < info.channels <= MAX_CHANNELS:
        raise AudioError(f"{path}: its header declares {info.channels} channels, more than {MAX_CHANNELS}")
    if not 0 < info.samplerate <= MAX_RATE:
        raise AudioError(f"{path}: its header declares a rate of {info.samplerate} Hz (at most {MAX_RATE})")
    return Header(int(info.frames), int(info.samplerate), int(info.channels))


def read(path: Path, max_seconds: float | None = None) -> tuple[np.ndarray, int]:
    """Samples as float32 in [-1, 1), shape (n, channels), and the rate, from any format libsndfile reads."""
    return _decode(path, max_seconds, mono=False)


def read_mono(path: Path, max_seconds: float | None = None) -> tuple[np.ndarray, int]:
    """float32 mono samples (channels averaged block by block) and the rate: never all channels at once."""
    return _decode(path, max_seconds, mono=True)


def _decode(path: Path, max_seconds: float | None, mono: bool) -> tuple[np.ndarray, int]:
    """Decode block by block after checking the header; AudioError beyond `max_seconds` or beyond the header."""
    import soundfile as sf

    head = header(path)
    if max_seconds is not None and head.seconds > max_seconds + 1.0 / head.rate:
        raise AudioError(f"{path}: {head.seconds:.1f} s of audio, longer than the {max_seconds:.1f} s its take allows")
    out = np.empty((min(head.frames, INITIAL_FRAMES),) + (() if mono else (head.channels,)), np.float32)
    block = max(1024, BLOCK_SAMPLES // head.channels)
    done = 0
    try:
        with sf.SoundFile(str(path)) as f:
            while done < head.frames:
                data = f.read(min(block, head.frames - done), dtype="float32", always_2d=True)
                if len(data) == 0:
                    break
                if done + len(data) > len(out):  # a compressed file's header may claim more than it holds: grow
                    out = _grown(out, min(head.frames, 2 * len(out) + len(data)), done)
                out[done:done + len(data)] = data.mean(axis=1) if mono else data
                done += len(data)
            if len(f.read(1, dtype="float32")):
                raise AudioError(f"{path}: holds more samples than its header declares ({head.frames})")
    except (RuntimeError, sf.LibsndfileError) as exc:
        raise AudioError(f"{path}: not a readable audio file ({exc})") from None
    if done == 0:
        raise AudioError(f"{path}: no audio samples")
    return out[:done], head.rate


def _grown(out: np.ndarray, frames: int, done: int) -> np.ndarray:
    bigger = np.empty((frames,) + out.shape[1:], out.dtype)
    bigger[:done] = out[:done]
    return bigger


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
