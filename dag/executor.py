"""Tasks in local worker processes (the default executor; dag/ray_executor.py is the other, dag/executors.py chooses)."""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queuelib
import threading
from concurrent.futures import Future
from multiprocessing.connection import wait

from .executor_base import THREADS, Executor, ProgressFn
from .worker import Outcome, Task, serve


class _Slot:
    """One worker process and the thread that feeds it: a death here fails only the task it was running."""

    def __init__(self, ctx, progress, pending: queuelib.Queue) -> None:
        self._ctx, self._progress, self._pending = ctx, progress, pending
        self.proc = None
        self.conn = None
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _spawn(self) -> None:
        os.environ.update(THREADS)  # read by the child's numerical libraries when they load
        self.conn, child = self._ctx.Pipe()
        self.proc = self._ctx.Process(target=serve, args=(child, self._progress), daemon=True)
        self.proc.start()
        child.close()

    def _loop(self) -> None:
        while True:
            job = self._pending.get()
            if job is None:
                break
            task, future = job
            if not future.set_running_or_notify_cancel():
                continue
            future.set_result(self._run(task))
        self.stop()

    def _run(self, task: Task) -> Outcome:
        if self.proc is None or not self.proc.is_alive():
            self._spawn()
        proc, conn = self.proc, self.conn
        try:
            conn.send(task)
            ready = wait([conn, proc.sentinel])
            if conn in ready:
                return conn.recv()
        except (EOFError, OSError):
            pass
        proc.join(timeout=5)
        code = proc.exitcode
        if self.proc is proc:
            self.proc = None
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        return Outcome(task.item_id, False, f"worker process died ({how}; killed or out of memory)")

    def stop(self, kill: bool = False) -> None:
        """End the worker process (at once with `kill`)."""
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if kill:
            proc.kill()
        else:
            try:
                self.conn.send(None)
            except OSError:
                proc.kill()
        proc.join(timeout=10)
        if proc.is_alive():
            proc.kill()
            proc.join()


class LocalExecutor(Executor):
    """`jobs` spawned worker processes, each fed by its own thread, that die with the runner (PR_SET_PDEATHSIG)."""

    def __init__(self, jobs: int, on_progress: ProgressFn) -> None:
        self.jobs = jobs
        self._ctx = mp.get_context("spawn")
        self._queue = self._ctx.Queue()
        self._pending: queuelib.Queue = queuelib.Queue()
        self._slots: list[_Slot] = []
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

    def submit(self, task: Task) -> Future:
        """Queue a task for the next free worker; a worker that dies fails only its own task, and is replaced."""
        if not self._slots:
            self._slots = [_Slot(self._ctx, self._queue, self._pending) for _ in range(self.jobs)]
        future: Future = Future()
        self._pending.put((task, future))
        return future

    def shutdown(self, cancel: bool = False) -> None:
        """Stop the workers: after their tasks, or at once with `cancel` (their stages' temp outs are discarded)."""
        if cancel:
            while True:
                try:
                    job = self._pending.get_nowait()
                except queuelib.Empty:
                    break
                if job is not None:
                    job[1].cancel()
            for slot in self._slots:
                slot.stop(kill=True)
        for _ in self._slots:
            self._pending.put(None)
        for slot in self._slots:
            slot.thread.join(timeout=30)
        self._slots = []
        self._stop.set()
        self._listener.join(timeout=1)
