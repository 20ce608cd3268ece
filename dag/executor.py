"""Where tasks run: a small interface, and local worker processes behind it (a Ray backend fits here)."""

from __future__ import annotations

import multiprocessing as mp
import queue as queuelib
import threading
from abc import ABC, abstractmethod
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable

from .worker import Outcome, Task, execute, init_worker

ProgressFn = Callable[[str, dict[str, Any]], None]


class Executor(ABC):
    """Runs tasks and reports progress events; the runner never sees processes."""

    @abstractmethod
    def submit(self, task: Task) -> Future:
        """Start a task; the future resolves to an Outcome (never raises for task failures)."""

    @abstractmethod
    def shutdown(self, cancel: bool = False) -> None:
        """Stop: wait for running tasks, or kill them at once when `cancel`."""


class LocalExecutor(Executor):
    """A pool of `jobs` spawned worker processes that die with the runner (PR_SET_PDEATHSIG)."""

    def __init__(self, jobs: int, on_progress: ProgressFn) -> None:
        self.jobs = jobs
        self._ctx = mp.get_context("spawn")
        self._queue = self._ctx.Queue()
        self._pool: ProcessPoolExecutor | None = None
        self._on_progress = on_progress
        self._stop = threading.Event()
        self._listener = threading.Thread(target=self._listen, daemon=True)
        self._listener.start()

    def _listen(self) -> None:
        while not self._stop.is_set():
            try:
                item_id, event = self._queue.get(timeout=0.2)
            except queuelib.Empty:
                continue
            except (EOFError, OSError):
                return
            self._on_progress(item_id, event)

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.jobs, mp_context=self._ctx, initializer=init_worker,
                                             initargs=(self._queue,))
        return self._pool

    def submit(self, task: Task) -> Future:
        """Send a task to a worker; a dead worker becomes a failed Outcome, and the pool is rebuilt."""
        result: Future = Future()
        try:
            inner = self._get_pool().submit(execute, task)
        except BrokenProcessPool:
            self._pool = None
            inner = self._get_pool().submit(execute, task)

        def done(f: Future) -> None:
            try:
                result.set_result(f.result())
            except BrokenProcessPool:
                self._pool = None
                result.set_result(Outcome(task.item_id, False, "worker process died (killed or out of memory)"))
            except BaseException as exc:  # noqa: BLE001
                result.set_result(Outcome(task.item_id, False, f"{type(exc).__name__}: {exc}"))

        inner.add_done_callback(done)
        return result

    def shutdown(self, cancel: bool = False) -> None:
        """Stop the pool; with `cancel`, kill the workers (their stages' temp outs are discarded)."""
        pool, self._pool = self._pool, None
        if pool is not None:
            if cancel:
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.kill()
            pool.shutdown(wait=True, cancel_futures=cancel)
        self._stop.set()
        self._listener.join(timeout=1)
