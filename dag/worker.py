"""Runs one task inside a worker process: output to the item's log, the call or command, the outcome."""

from __future__ import annotations

import ctypes
import importlib
import logging
import os
import signal
import stat
import subprocess
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import faults
from .context import StageContext

_queue = None


@dataclass
class Task:
    """One item to execute; plain data so it crosses process boundaries."""

    item_id: str
    stage: str
    item: str | None
    root: str
    log_path: str
    call: str | None = None
    argv: list[str] | None = None
    params: dict[str, Any] = field(default_factory=dict)
    deps: list[str] = field(default_factory=list)
    outs: list[str] = field(default_factory=list)
    declared_outs: list[str] = field(default_factory=list)
    jobs: int = 1
    resources: dict[str, float] = field(default_factory=lambda: {"cpus": 1.0, "gpus": 0.0, "memory": 0})
    attempt: int = 1  # > 1 when an executor retries a task whose worker or node was lost


@dataclass
class Outcome:
    """How a task ended: ok, or a one-line error (details in the log)."""

    item_id: str
    ok: bool
    error: str = ""
    peak_rss_mb: float = 0.0  # the item's peak resident memory (its worker's, or its command's)


def _reset_peak_rss() -> None:
    """Restart this process's resident-memory high-water mark (Linux: clear_refs 5), so it measures one item."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass  # elsewhere the mark covers the worker's life: still an upper bound


def _peak_rss_mb() -> float:
    """This process's resident-memory high-water mark in MiB."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _die_with_parent() -> None:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: never outlive the runner
    except (OSError, AttributeError):
        pass


def init_worker(queue) -> None:
    """Process-pool initializer: progress channel, parent-death signal, default SIGINT."""
    global _queue
    _queue = queue
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the runner decides what Ctrl-C does


def serve(conn, queue) -> None:
    """Worker process main: run the tasks received on `conn` one at a time, sending back each Outcome."""
    init_worker(queue)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            outcome = execute(task)
        except Exception as exc:  # noqa: BLE001 - e.g. the log itself could not be written (disk full)
            outcome = Outcome(task.item_id, False, f"{' '.join(str(exc).split()) or type(exc).__name__}")
        conn.send(outcome)


class _Forward(logging.Handler):
    """Sends a stage's warnings to the runner's console as well as to its log."""

    def __init__(self, item_id: str) -> None:
        super().__init__(logging.WARNING)
        self.send = _report(item_id)

    def emit(self, record: logging.LogRecord) -> None:
        self.send({"warning": " ".join(record.getMessage().split())})


def _report(item_id: str):
    def send(event: dict[str, Any]) -> None:
        if _queue is not None:
            _queue.put((item_id, event))

    return send


def _open_log(path: str) -> tuple[int | None, str]:
    """The item's log opened for writing (a descriptor), never through a link nor into a FIFO planted in its place;
    else None and why."""
    folder = os.path.dirname(path)
    shown = os.path.join(os.path.basename(folder), os.path.basename(path))
    if os.path.islink(folder):
        return None, f"{folder}: a symlink: a2f writes its logs only inside the workspace"
    os.makedirs(folder, exist_ok=True)
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as exc:
        return None, f"{shown}: cannot write the log here ({exc.strerror}: a symlink or a FIFO is not followed)"
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        return None, f"{shown}: not a regular file: the log is not written there"
    os.set_blocking(fd, True)
    return fd, ""


def execute(task: Task) -> Outcome:
    """Run a task with stdout/stderr (fd 1 and 2) sent to its log file."""
    fd, why = _open_log(task.log_path)
    if fd is None:
        return Outcome(task.item_id, False, why)
    saved = os.dup(1), os.dup(2)
    sys.stdout.flush()
    sys.stderr.flush()
    with open(fd, "w", buffering=1, encoding="utf-8") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        handler = logging.StreamHandler(log)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        logger = logging.getLogger(f"a2f.{task.item_id}")
        logger.handlers[:] = [handler, _Forward(task.item_id)]
        logger.setLevel(logging.INFO)
        logger.propagate = False
        old_out, old_err = sys.stdout, sys.stderr
        sys.stdout = sys.stderr = log
        try:
            _reset_peak_rss()
            outcome = _run(task, logger)
            outcome.peak_rss_mb = max(outcome.peak_rss_mb, _peak_rss_mb())
            return outcome
        finally:
            sys.stdout, sys.stderr = old_out, old_err
            log.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _run(task: Task, logger: logging.Logger) -> Outcome:
    faults.point(f"start:{task.stage}")
    os.chdir(task.root)
    if task.argv is not None:
        logger.info("cmd: %s", " ".join(task.argv))
        try:
            proc = subprocess.Popen(task.argv, cwd=task.root, stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)
        except OSError as exc:
            return Outcome(task.item_id, False, f"cannot start '{task.argv[0]}': {exc.strerror}")
        _, status, usage = os.wait4(proc.pid, 0)  # the command's own peak memory, not all children's
        proc.returncode = code = os.waitstatus_to_exitcode(status)
        peak = usage.ru_maxrss / 1024
        if code != 0:
            how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
            return Outcome(task.item_id, False, f"command failed ({how})", peak)
        return Outcome(task.item_id, True, "", peak)
    if task.root not in sys.path:
        sys.path.insert(0, task.root)
    module_name, func_name = task.call.split(":")
    ctx = StageContext(Path(task.root), task.stage, task.item, [Path(d) for d in task.deps],
                       [Path(o) for o in task.outs], task.declared_outs, task.jobs, logger, _report(task.item_id))
    try:
        func = getattr(importlib.import_module(module_name), func_name)
        func(task.params, ctx)
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line, traceback in the log
        traceback.print_exc()
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if not getattr(exc, "user_facing", False) and not isinstance(exc, (ValueError, OSError)):
            msg = f"{type(exc).__name__}: {msg}"
        return Outcome(task.item_id, False, msg)
    return Outcome(task.item_id, True)
