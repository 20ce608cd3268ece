"""Stage calls that a package has moved: the literal `MOVED` (module -> module) and `MOVED_CALLS` (call -> call)
tables in the package's `__init__.py`, read without running it, so old workspaces' pipelines.yaml still run."""

from __future__ import annotations

import ast
from pathlib import Path

from .codever import find_module

_MAX_INIT = 1 << 20  # a package's __init__.py read for its tables: at most 1 MiB


def _tables(package: str, root: Path) -> dict[str, dict]:
    """The literal dict assignments MOVED and MOVED_CALLS of a package's __init__.py (empty where absent or odd)."""
    init = find_module(package, root)
    if init is None or init.name != "__init__.py" or init.stat().st_size > _MAX_INIT:
        return {}
    try:
        tree = ast.parse(init.read_bytes())
    except (SyntaxError, ValueError, OSError):
        return {}
    out: dict[str, dict] = {}
    for node in tree.body:
        target = node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1 else \
            node.target if isinstance(node, ast.AnnAssign) else None
        if isinstance(target, ast.Name) and target.id in ("MOVED", "MOVED_CALLS") and node.value is not None:
            try:
                value = ast.literal_eval(node.value)
            except ValueError:
                continue
            if isinstance(value, dict):
                out[target.id] = {k: v for k, v in value.items() if isinstance(k, str) and isinstance(v, str)}
    return out


def moved_call(call: str, root: Path = Path(".")) -> str | None:
    """The call that `call` (module:function) has become, or None when its package records no move."""
    module, func = call.split(":")
    tables = _tables(module.split(".")[0], root)
    if call in tables.get("MOVED_CALLS", {}):
        return tables["MOVED_CALLS"][call]
    if module in tables.get("MOVED", {}):
        return f"{tables['MOVED'][module]}:{func}"
    return None
