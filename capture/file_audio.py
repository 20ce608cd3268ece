"""Host audio from a WAV file behind sounddevice's InputStream interface, paced by a clock: a capture without a
microphone (the tests), each block handed to the callback when the clock reaches its last sample's time."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

BLOCK = 1024  # samples per callback, as a sound card's period


def file_rate(path: Path) -> int:
    """The WAV file's sample rate (the rate the stream must be opened at)."""
    from . import wav

    return int(wav.header(path).rate)


class FileInputStream:
    """`FileInputStream(path, clock)(samplerate=, channels=, dtype=, callback=)` stands where sounddevice.InputStream
    is called: start() plays the file's first channel through `callback(indata, frames, time_info, status)` in
    blocks paced by `clock`, stop() ends it (it also ends at the file's end). `drift` stands for a sound card whose
    sample clock runs apart from the host's: the file's samples are handed over at rate x (1 + drift) a second of
    `clock` (200e-6: a card 200 ppm fast)."""

    latency = 0.0  # seconds from a sample entering to its block being handed over, beyond the block itself

    def __init__(self, path: Path, clock: Callable[[], float], block: int = BLOCK, drift: float = 0.0) -> None:
        self.path, self.clock, self.block, self.drift = Path(path), clock, block, drift
        self.callback: Callable | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.done = threading.Event()  # set when the whole file was handed over (or the stream stopped)
        self.t0: float | None = None  # the clock when the first sample entered (start())

    def __call__(self, samplerate: int, channels: int, dtype: str, callback: Callable) -> "FileInputStream":
        from . import wav

        audio, rate = wav.read(self.path)
        if rate != samplerate or channels != 1 or dtype != "float32":
            raise ValueError(f"{self.path}: {rate} Hz file opened as {samplerate} Hz, {channels} channel(s), {dtype}")
        self.audio = audio[:, 0].copy()
        self.rate, self.callback = rate, callback
        return self

    def start(self) -> None:
        """Begin handing blocks to the callback, the first at clock() + one block's length."""
        self.t0 = self.clock()
        self._thread = threading.Thread(target=self._run, args=(self.t0,), daemon=True, name="file-audio")
        self._thread.start()

    def _run(self, t0: float) -> None:
        status = SimpleNamespace(input_overflow=False)
        n = len(self.audio)
        for at in range(0, n, self.block):
            end = min(at + self.block, n)
            due = t0 + end / (self.rate * (1.0 + self.drift))
            while (wait := due - self.clock()) > 0:
                if self._stop.wait(min(wait, 0.002)):
                    self.done.set()
                    return
            self.callback(self.audio[at:end, None], end - at, None, status)
        self.done.set()

    def stop(self) -> None:
        """Stop handing over blocks and wait for the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


def scaled_clock(speed: float, t0: float | None = None, base: Callable[[], float] = time.monotonic) -> Callable[[], float]:
    """A clock running `speed` times as fast as `base` from `t0` (default: now), where both read `t0`: a capture
    replayed faster than real time (time.monotonic is one clock for every process of the machine)."""
    t0 = base() if t0 is None else t0

    def clock() -> float:
        return t0 + (base() - t0) * speed

    return clock
