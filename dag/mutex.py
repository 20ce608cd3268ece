"""One runner per workspace: an flock'ed file holding the owner's pid, released even on SIGKILL."""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path

from .errors import LockedError


class WorkspaceMutex:
    """Held for the whole of `a2f run`; a dead holder's lock is free again by construction (flock)."""

    def __init__(self, root: Path) -> None:
        self.path = root / ".a2f" / "run.lock"
        self.fd: int | None = None
        self.took_over: dict | None = None

    def acquire(self, command: str) -> None:
        """Take the workspace or raise LockedError naming the holder."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read(fd)
            os.close(fd)
            who = f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, since {holder.get('since', '?')}"
            raise LockedError(f"workspace {self.path.parent.parent} is busy: another a2f run holds it ({who}: {holder.get('command', '')})") from None
        previous = _read(fd)
        if previous.get("pid") and previous.get("active"):
            self.took_over = previous  # its process died without releasing: we take over
        info = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%d %H:%M:%S"),
                "command": command, "active": True}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self.fd = fd

    def release(self) -> None:
        """Mark the lock free and unlock it."""
        if self.fd is None:
            return
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, b'{"active": false}', 0)
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)
        self.fd = None


def _read(fd: int) -> dict:
    try:
        data = os.pread(fd, 4096, 0)
        doc = json.loads(data or b"{}")
        return doc if isinstance(doc, dict) else {}
    except (OSError, ValueError):
        return {}
