"""Where tasks run: the interface every executor implements, and the environment its workers get."""

from __future__ import annotations

from abc import ABC, abstractmethod
from concurrent.futures import Future
from typing import Any, Callable

from .worker import Task

ProgressFn = Callable[[str, dict[str, Any]], None]
# one thread per worker in BLAS and OpenMP: threaded reductions sum in an order that depends on the thread count,
# so results would differ with -j and the machine's cores; a stage that wants threads asks for them (train.threads)
THREADS = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                                  "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")}


class Executor(ABC):
    """Runs tasks and reports progress events; the runner never sees processes."""

    def capacity(self) -> float:
        """CPUs the runner may keep busy at once."""
        return float(getattr(self, "jobs", 1))

    @abstractmethod
    def submit(self, task: Task) -> Future:
        """Start a task; the future resolves to an Outcome (never raises for task failures)."""

    @abstractmethod
    def shutdown(self, cancel: bool = False) -> None:
        """Stop: wait for running tasks, or kill them at once when `cancel`."""
