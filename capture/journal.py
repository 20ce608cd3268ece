"""A crash-safe frame journal: every frame the checker passes on, appended with one write each.

depthai's recorders buffer (after a SIGKILL, RecordVideo's .mcap metadata is empty and the .avi lacks
its last second), so the checker also appends each frame here. A clean stop deletes the journal; after
a crash, `a2f capture --recover` rebuilds the recordings from it, losing at most a torn last record.
"""

from __future__ import annotations

import os
import struct
import threading
from pathlib import Path
from typing import Iterator

import numpy as np

JOURNAL_DIR = "journal"
MAGIC = b"A2FJ"
_HEAD = struct.Struct("<4sqdHHBI")  # magic, seq, timestamp, width, height, kind, payload bytes
KIND_BGR_PNG, KIND_RAW16, KIND_PACKET = 0, 1, 2  # PACKET: a datagram as received (Live Link Face)


class Journal:
    """Append-only per-stream files under `folder/journal/`."""

    def __init__(self, folder: Path) -> None:
        self.dir = folder / JOURNAL_DIR
        self.dir.mkdir(parents=True, exist_ok=True)
        self._fds: dict[str, int] = {}
        self._lock = threading.Lock()

    def append(self, stream: str, seq: int, ts: float, frame: np.ndarray) -> None:
        """Add one frame (BGR uint8 is stored as lossless PNG, uint16 depth raw)."""
        import cv2

        if frame.dtype == np.uint16:
            kind, payload = KIND_RAW16, np.ascontiguousarray(frame).tobytes()
        else:
            ok, buf = cv2.imencode(".png", frame, [cv2.IMWRITE_PNG_COMPRESSION, 1])
            if not ok:
                raise RuntimeError("PNG encoding of a journal frame failed")
            kind, payload = KIND_BGR_PNG, buf.tobytes()
        head = _HEAD.pack(MAGIC, int(seq), float(ts), frame.shape[1], frame.shape[0], kind, len(payload))
        self._write(stream, head + payload)

    def append_packet(self, stream: str, seq: int, ts: float, payload: bytes) -> None:
        """Add one datagram's bytes as received, stamped with its arrival time."""
        self._write(stream, _HEAD.pack(MAGIC, int(seq), float(ts), 0, 0, KIND_PACKET, len(payload)) + payload)

    def _write(self, stream: str, record: bytes) -> None:
        with self._lock:
            fd = self._fds.get(stream)
            if fd is None:
                fd = os.open(self.dir / f"{stream}.bin", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
                self._fds[stream] = fd
        os.write(fd, record)  # one write: a kill leaves whole records and at most one torn tail

    def close(self) -> None:
        """Close the files (the journal stays until `discard`)."""
        for fd in self._fds.values():
            os.close(fd)
        self._fds.clear()

    def discard(self) -> None:
        """Delete the journal after the recordings were finalised."""
        self.close()
        for f in self.dir.glob("*.bin"):
            f.unlink()
        self.dir.rmdir()


def read(folder: Path, stream: str) -> Iterator[tuple[int, float, np.ndarray]]:
    """Frames of one stream from a journal, stopping quietly at a torn or corrupt tail."""
    import cv2

    path = folder / JOURNAL_DIR / f"{stream}.bin"
    if not path.is_file():
        return
    with open(path, "rb") as fh:
        while True:
            head = fh.read(_HEAD.size)
            if len(head) < _HEAD.size:
                return
            magic, seq, ts, w, h, kind, n = _HEAD.unpack(head)
            if magic != MAGIC:
                return
            payload = fh.read(n)
            if len(payload) < n:
                return
            if kind == KIND_RAW16:
                frame = np.frombuffer(payload, "<u2").reshape(h, w).copy()
            else:
                frame = cv2.imdecode(np.frombuffer(payload, np.uint8), cv2.IMREAD_COLOR)
                if frame is None:
                    return
            yield seq, ts, frame


def read_packets(folder: Path, stream: str, max_bytes: int) -> Iterator[tuple[int, float, bytes]]:
    """Datagrams of one stream from a journal, stopping quietly at a torn or corrupt tail (or a record over `max_bytes`)."""
    path = folder / JOURNAL_DIR / f"{stream}.bin"
    if not path.is_file():
        return
    with open(path, "rb") as fh:
        while len(head := fh.read(_HEAD.size)) == _HEAD.size:
            magic, seq, ts, _, _, kind, n = _HEAD.unpack(head)
            if magic != MAGIC or kind != KIND_PACKET or n > max_bytes:
                return
            payload = fh.read(n)
            if len(payload) < n:
                return
            yield seq, ts, payload
