"""Items as Ray tasks: the same worker code as local processes, scheduled by each stage's resources.

The driver (`a2f run`) keeps the workspace mutex and is the only writer of pipelines.lock; a task runs
`worker.execute` on some node, writing into the item's temporary outs on the shared filesystem, and returns
its Outcome; the driver renames and hashes. Progress events come back through a Ray queue. A task lost with
its worker or node (a system failure) is resubmitted up to `RETRIES` times and counted; a stage's own failure
is an Outcome, never retried. A head that stops answering (its GCS port refuses or times out) for `LOST_AFTER`
seconds, or a collector thread that fails, marks the executor `lost`: the runner then stops in one line, well
before Ray's own 60 s reconnect limit would end the process. The workspace must be at the same path on every node (a shared POSIX filesystem
with atomic rename within a folder: local disk for one machine, NFSv4, CephFS, Lustre, GPFS).
"""

from __future__ import annotations

import os
import socket
import threading
import time
from concurrent.futures import Future
from typing import Any, Callable

from .executor_base import THREADS, Executor, ProgressFn
from .worker import Outcome, Task

RETRIES = 3
LOST_AFTER = 10.0  # seconds the head's GCS may be unreachable before the run gives the cluster up
PROBE_EVERY = 1.0


def _reachable(address: str, timeout: float = 2.0) -> bool:
    """Whether a TCP connection to `host:port` opens (the head's GCS answers)."""
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False


def _gcs_address(ray, address: str | None) -> str | None:
    """The head's GCS `host:port` to probe: the address given, else the one of the cluster started here."""
    if address and address != "auto" and not address.startswith("ray://"):
        return address
    try:
        return ray.get_runtime_context().gcs_address
    except Exception:  # noqa: BLE001 - an older Ray or a client-mode connection: no probe
        return None


def _run_remote(task: Task, queue) -> Outcome:
    """Ray task body: the local worker's code, with progress sent to the driver's queue."""
    from . import worker

    worker._queue = queue
    return worker.execute(task)


def _fresh_outs(task: Task) -> None:
    """Empty the temporary outs a lost attempt may have half-written, so the retry starts from nothing."""
    import shutil
    from pathlib import Path

    if task.call is None:  # a cmd stage writes its outs in place; the runner set the old ones aside
        return
    for tmp, declared in zip(task.outs, task.declared_outs):
        path = Path(tmp)
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()
        if declared.endswith("/"):
            path.mkdir(parents=True, exist_ok=True)


class RayExecutor(Executor):
    """Submits each task to a Ray cluster (started on this machine when no address is given)."""

    def __init__(self, address: str | None, jobs: int | None, on_progress: ProgressFn,
                 say: Callable[[str], None] = print) -> None:
        host = (address or "").rsplit(":", 1)[0].removeprefix("ray://")
        loopback = not address or host in ("127.0.0.1", "localhost")
        if loopback:  # else Ray swaps 127.0.0.1 for the machine's interface address, where nothing listens
            os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
        import ray
        from ray.util.queue import Queue

        self._ray = ray
        self._say = say
        if not ray.is_initialized():
            extra: dict[str, Any] = {} if address else {"num_cpus": jobs, "include_dashboard": False}
            if loopback:
                extra["_node_ip_address"] = "127.0.0.1"
            ray.init(address=address, runtime_env={"env_vars": dict(THREADS)}, log_to_driver=False,
                     configure_logging=False, **extra)
        cluster_cpus = float(ray.cluster_resources().get("CPU", 1))
        self.jobs = float(jobs) if jobs else cluster_cpus
        self._queue = Queue()
        self._remote = ray.remote(max_retries=0)(_run_remote)
        self._refs: dict[Any, tuple[Task, Future]] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.retried: dict[str, int] = {}
        self._on_progress = on_progress
        self.lost: str | None = None
        self._gcs = _gcs_address(ray, address)
        self._threads = [threading.Thread(target=self._listen, daemon=True), threading.Thread(target=self._collect, daemon=True),
                         threading.Thread(target=self._watch, daemon=True)]
        for t in self._threads:
            t.start()

    def capacity(self) -> float:
        """CPUs to keep busy: -j when given, else the cluster's."""
        return self.jobs

    def _options(self, task: Task) -> dict[str, Any]:
        r = task.resources
        opts: dict[str, Any] = {"num_cpus": r.get("cpus", 1.0), "num_gpus": r.get("gpus", 0.0)}
        if r.get("memory"):
            opts["memory"] = int(r["memory"])
        return opts

    def _largest_node(self) -> dict[str, float]:
        nodes = [n.get("Resources", {}) for n in self._ray.nodes() if n.get("Alive")]
        return {k: max((n.get(k, 0.0) for n in nodes), default=0.0) for k in ("CPU", "GPU")}

    def submit(self, task: Task) -> Future:
        """Send a task to the cluster; the future resolves to its Outcome (at once, failed, when no node could
        ever hold it: Ray would wait for such a node forever)."""
        future: Future = Future()
        big = self._largest_node()
        for key, need in (("CPU", task.resources.get("cpus", 1.0)), ("GPU", task.resources.get("gpus", 0.0))):
            if need > big[key]:
                future.set_result(Outcome(task.item_id, False, f"resources: asks for {need:g} {key}s; the largest node "
                                                               f"of the cluster has {big[key]:g}"))
                return future
        self._send(task, future)
        return future

    def _send(self, task: Task, future: Future) -> None:
        ref = self._remote.options(**self._options(task)).remote(task, self._queue)
        with self._lock:
            self._refs[ref] = (task, future)

    def _lose(self, why: str) -> None:
        """Give the cluster up: the runner sees `lost` and stops; no further Ray call is made."""
        if self.lost is None:
            self.lost = why
        self._stop.set()

    def _watch(self) -> None:
        """Probe the head every second; unreachable for LOST_AFTER seconds, the cluster is lost."""
        down_since = None
        while self._gcs and not self._stop.wait(PROBE_EVERY):
            if _reachable(self._gcs):
                down_since = None
            elif down_since is None:
                down_since = time.monotonic()
            elif time.monotonic() - down_since >= LOST_AFTER:
                self._lose(f"lost the Ray cluster: its head at {self._gcs} has not answered for {LOST_AFTER:g} s")

    def _collect(self) -> None:
        try:
            self._collect_loop()
        except Exception as exc:  # noqa: BLE001 - any failure here would leave the runner waiting forever
            self._lose(f"lost the Ray cluster: collecting results failed ({type(exc).__name__}: "
                       f"{str(exc).splitlines()[0][:200] if str(exc) else ''})")

    def _collect_loop(self) -> None:
        ray = self._ray
        while not self._stop.is_set():
            with self._lock:
                refs = list(self._refs)
            if not refs:
                self._stop.wait(0.05)
                continue
            done, _ = ray.wait(refs, num_returns=1, timeout=0.2)
            for ref in done:
                with self._lock:
                    task, future = self._refs.pop(ref)
                self._finish(ref, task, future)

    def _finish(self, ref, task: Task, future: Future) -> None:
        ray = self._ray
        try:
            future.set_result(ray.get(ref))
        except (ray.exceptions.TaskCancelledError, ray.exceptions.RayTaskError) as exc:
            future.set_result(Outcome(task.item_id, False, f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"))
        except ray.exceptions.LocalRayletDiedError:  # this machine's raylet is gone: nothing more can be sent
            future.set_result(Outcome(task.item_id, False, "lost with the Ray cluster (this machine's raylet died)"))
            self._lose("lost the Ray cluster: the raylet on this machine died")
        except ray.exceptions.RayError as exc:  # the worker or its node was lost: a system failure, retried
            if task.attempt > RETRIES:
                future.set_result(Outcome(task.item_id, False, f"lost {task.attempt} times on the cluster "
                                                                 f"({type(exc).__name__}); not retried again"))
                return
            self.retried[task.item_id] = self.retried.get(task.item_id, 0) + 1
            self._say(f"  {task.item_id}: {type(exc).__name__} (worker or node lost); retry {task.attempt}/{RETRIES}")
            task.attempt += 1
            _fresh_outs(task)
            self._send(task, future)

    def _listen(self) -> None:
        while not self._stop.is_set():
            try:
                item_id, event = self._queue.get(timeout=0.2)
            except Exception:  # noqa: BLE001 - Empty, or the queue actor gone at shutdown
                continue
            self._on_progress(item_id, event)

    def shutdown(self, cancel: bool = False) -> None:
        """Stop collecting; with `cancel`, cancel every outstanding task (force-killing its worker)."""
        if self.lost is not None:  # a Ray call now could wait on the dead head until Ray ends the process
            self._stop.set()
            return
        if cancel:
            with self._lock:
                refs = list(self._refs)
            for ref in refs:
                try:
                    self._ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - already finished
                    pass
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2)
        try:
            self._ray.kill(self._queue.actor)
        except Exception:  # noqa: BLE001
            pass
