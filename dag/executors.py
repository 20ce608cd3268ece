"""Which executor a run gets: local worker processes, or Ray tasks (imported only when chosen)."""

from __future__ import annotations

import os
from typing import Any, Callable

from .errors import SpecError
from .executor import LocalExecutor
from .executor_base import Executor, ProgressFn

KINDS = ("local", "ray")


def choose(opts, params: dict[str, Any]) -> tuple[str, str | None]:
    """The executor kind and Ray address: the run's flags, else A2F_EXECUTOR / A2F_RAY_ADDRESS, else params.yaml's
    `executor: {kind, address}`, else local."""
    block = params.get("executor") or {}
    if not isinstance(block, dict):
        raise SpecError("params.yaml: executor: expected a mapping like {kind: ray, address: auto}")
    kind = opts.executor or os.environ.get("A2F_EXECUTOR") or block.get("kind") or "local"
    if kind not in KINDS:
        raise SpecError(f"executor {kind!r}: one of {', '.join(KINDS)} (--executor, A2F_EXECUTOR, params.yaml executor.kind)")
    address = opts.address or os.environ.get("A2F_RAY_ADDRESS") or block.get("address")
    return kind, (str(address) if address else None)


def make_executor(opts, params: dict[str, Any], on_progress: ProgressFn, say: Callable[[str], None]) -> Executor:
    """The executor a run asked for (Ray is imported only when chosen)."""
    kind, address = choose(opts, params)
    if kind == "ray":
        from .ray_executor import RayExecutor

        return RayExecutor(address, opts.jobs or None, on_progress, say)
    return LocalExecutor(max(1, opts.jobs or 1), on_progress)
