"""What one item of a stage needs to run: `resources: {cpus: 1, gpus: 0, memory: 2GB}` in pipelines.yaml.

The local executor counts CPUs against `-j` (and GPUs against the GPUs it sees); the Ray executor hands all three
to Ray's scheduler. Resources never change what an item computes, so they are not part of its definition hash.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

_SIZE = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([KMGT]?i?B?)?\s*$", re.IGNORECASE)
_UNITS = {"": 1, "B": 1, "K": 10**3, "KB": 10**3, "KIB": 2**10, "M": 10**6, "MB": 10**6, "MIB": 2**20,
          "G": 10**9, "GB": 10**9, "GIB": 2**30, "T": 10**12, "TB": 10**12, "TIB": 2**40}
KEYS = ("cpus", "gpus", "memory")


@dataclass(frozen=True)
class Resources:
    """CPUs and GPUs (may be fractional) and memory in bytes (0: not stated) per item."""

    cpus: float = 1.0
    gpus: float = 0.0
    memory: int = 0

    def as_dict(self) -> dict[str, float]:
        """Plain form for a Task."""
        return {"cpus": self.cpus, "gpus": self.gpus, "memory": self.memory}


def parse_memory(value: Any) -> int:
    """Bytes from 2GB, 512MiB, 1.5G or a plain number; ValueError otherwise."""
    if isinstance(value, bool):
        raise ValueError(f"{value!r} is not a size (e.g. 2GB)")
    if isinstance(value, (int, float)):
        if value < 0:
            raise ValueError(f"{value!r} is negative")
        return int(value)
    m = _SIZE.match(str(value))
    if not m or (m.group(2) or "").upper() not in _UNITS:
        raise ValueError(f"{str(value)[:20]!r} is not a size (e.g. 2GB, 512MiB)")
    return int(float(m.group(1)) * _UNITS[(m.group(2) or "").upper()])


def parse(raw: Any) -> Resources:
    """A stage's `resources` mapping; ValueError names the key at fault."""
    if raw is None:
        return Resources()
    if not isinstance(raw, dict):
        raise ValueError("expected a mapping like {cpus: 1, gpus: 0, memory: 2GB}")
    unknown = sorted(set(map(str, raw)) - set(KEYS))
    if unknown:
        raise ValueError(f"unknown key '{unknown[0]}' (allowed: {', '.join(KEYS)})")
    out = {}
    for key in ("cpus", "gpus"):
        value = raw.get(key, Resources.__dataclass_fields__[key].default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0 or (key == "cpus" and value == 0):
            raise ValueError(f"{key}: {value!r} is not a {'positive' if key == 'cpus' else 'non-negative'} number")
        out[key] = float(value)
    try:
        out["memory"] = parse_memory(raw.get("memory", 0))
    except ValueError as exc:
        raise ValueError(f"memory: {exc}") from None
    return Resources(**out)
