"""Named kill points for the fault campaign: A2F_KILL_AT=POINT:N SIGKILLs the whole process group at the Nth
time this process passes POINT (bench/faults.py; unset, every point is a no-op costing one dict lookup).

Points: `hash` (hashing a dep or out), `commit` (outs renamed into place, lock entry not yet written),
`locked` (just after an item's lock entry was journaled), `start:STAGE` (a worker starting an item), `progress:STAGE` (an item
reporting progress, i.e. in the middle of its work), `push` (`a2f push` has uploaded a part), `push-mid` (an object's
bytes are written, its upload not yet completed; the manifest's too: bench/remote_faults.py).
"""

from __future__ import annotations

import os
import signal

_ARMED: tuple[str, int] | None = None
_HITS: dict[str, int] = {}


def _arm() -> tuple[str, int] | None:
    spec = os.environ.get("A2F_KILL_AT", "")
    name, _, count = spec.rpartition(":")
    if not name or not count.isdigit():
        return None
    return name, int(count)


_ARMED = _arm()


def point(name: str) -> None:
    """Pass kill point `name`."""
    if _ARMED is None or _ARMED[0] != name:
        return
    _HITS[name] = _HITS.get(name, 0) + 1
    if _HITS[name] >= _ARMED[1]:
        os.killpg(os.getpgrp(), signal.SIGKILL)
