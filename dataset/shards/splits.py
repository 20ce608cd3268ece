"""Train / validation / test by take, never by frame: pinned splits hold, and a take's split is recorded once.

A take's split is, in order: the split pinned in its session.json (`a2f add-take --split`); else the
split recorded for it when it was first sharded; else drawn now. Drawing is by a hash of seed and take
id (test below `test`, validation below `test + validation`, train above). A small subset (3 to 9
takes) is first given its quota of test and validation takes (at least one each) from the new takes in
hash order, so that it trains, validates and is scored. That choice depends on which takes are there,
so it is made once and recorded: no rule on the set of takes alone can give every 3-take subset all
three splits and never move a take when a fourth arrives, hence the record.
"""

from __future__ import annotations

import hashlib

SPLITS = ("train", "validation", "test")
SMALL = 10


def hash_unit(seed: int, take_id: str) -> float:
    """A take's position in [0, 1), fixed by seed and id."""
    digest = hashlib.sha256(f"{seed}:{take_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2 ** 64


def _by_hash(u: float, validation: float, test: float) -> str:
    return "test" if u < test else "validation" if u < test + validation else "train"


def assign(take_ids: list[str], seed: int, validation: float, test: float, pinned: dict[str, str] | None = None,
           recorded: dict[str, str] | None = None) -> dict[str, str]:
    """Split of each take of one subset, keeping pinned and recorded splits."""
    pinned = pinned or {}
    recorded = recorded or {}
    out = {t: pinned.get(t) or recorded[t] for t in take_ids if t in pinned or t in recorded}
    new = sorted((t for t in take_ids if t not in out), key=lambda t: (hash_unit(seed, t), t))
    n = len(take_ids)
    if 3 <= n < SMALL:
        quota = {"test": max(1, round(test * n)), "validation": max(1, round(validation * n))}
        for role in ("test", "validation"):
            while new and list(out.values()).count(role) < quota[role]:
                out[new.pop(0)] = role
        for t in new:
            out[t] = "train"
        return out
    for t in new:
        out[t] = _by_hash(hash_unit(seed, t), validation, test)
    if new and "train" not in out.values():
        out[new[-1]] = "train"  # one or two takes: never leave a subset with nothing to train on
    return out
