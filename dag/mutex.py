"""One runner per workspace: an flock'ed file holding the owner's pid, released even on SIGKILL."""

from __future__ import annotations

import fcntl
import functools
import json
import os
import socket
import time
from pathlib import Path
from typing import Any, Callable

from .errors import LockedError, UserError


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


RECORDS_WAIT_S = 60.0  # how long a record command waits for another one to finish (A2F_RECORDS_WAIT_S)


class RecordsLock:
    """Held by a command for its read-modify-write of workspace records (catalog.yaml, params.yaml's qa.accept,
    take folders) and by `a2f run` while it reads them at its start: a blocking flock on `.a2f/records.lock`
    that waits at most `wait_s`, then raises LockedError naming the holder. A dead holder's lock is free (flock)."""

    def __init__(self, root: Path, command: str, wait_s: float | None = None) -> None:
        self.root = Path(root)
        self.path = self.root / ".a2f" / "records.lock"
        self.command = command
        self.wait_s = _wait_s() if wait_s is None else wait_s
        self.fd: int | None = None

    def __enter__(self) -> "RecordsLock":
        state = self.path.parent
        if state.is_symlink():
            raise UserError(f"{state}: a link; a2f keeps its state in a real folder of the workspace", code=2)
        state.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        deadline = time.monotonic() + self.wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    holder = _read(fd)
                    os.close(fd)
                    raise LockedError(f"workspace {self.root}: records busy for over {self.wait_s:g} s: held by "
                                      f"pid {holder.get('pid', '?')} ({holder.get('command', '?')}, since "
                                      f"{holder.get('since', '?')}); {self.command} changed nothing") from None
                time.sleep(0.02)
        info = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%d %H:%M:%S"),
                "command": self.command}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self.fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self.fd is None:
            return
        os.ftruncate(self.fd, 0)
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)
        self.fd = None


def _wait_s() -> float:
    try:
        return max(0.0, float(os.environ.get("A2F_RECORDS_WAIT_S", RECORDS_WAIT_S)))
    except ValueError:
        return RECORDS_WAIT_S


def holding_workspace(command: str) -> Callable:
    """Decorate a CLI entry (`args.C` the workspace) to hold the run mutex throughout: for a command that reads what
    `a2f run` writes (`a2f push`), so no run and no second such command changes it meanwhile (LockedError, exit 3)."""
    def wrap(entry: Callable) -> Callable:
        @functools.wraps(entry)
        def held(args: Any) -> Any:
            mutex = WorkspaceMutex(Path(args.C).resolve())
            mutex.acquire(command)
            try:
                return entry(args)
            finally:
                mutex.release()
        return held
    return wrap
