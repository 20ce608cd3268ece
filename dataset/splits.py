"""Train / validation / test by take, never by frame: a take's split is a hash of its id, stable as takes are added."""

from __future__ import annotations

import hashlib

SPLITS = ("train", "validation", "test")
SMALL = 10


def hash_unit(seed: int, take_id: str) -> float:
    """A take's position in [0, 1), fixed by seed and id."""
    digest = hashlib.sha256(f"{seed}:{take_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2 ** 64


def assign(take_ids: list[str], seed: int, validation: float, test: float) -> dict[str, str]:
    """Split of each take of one subset.

    By hash: test below `test`, validation below `test + validation`, train above. A small subset (3 to 9
    takes) that the hash leaves without one of the splits gives it the take nearest its interval from a
    split that has several, so that every such subset trains, validates and is scored; that one choice
    can move when takes are added to a small subset. From 10 takes on, a take's split never changes.
    """
    u = {t: hash_unit(seed, t) for t in take_ids}
    bounds = {"test": (0.0, test), "validation": (test, test + validation), "train": (test + validation, 1.0)}
    out = {t: next(r for r, (lo, hi) in bounds.items() if lo <= v < hi or (r == "train" and v >= lo)) for t, v in u.items()}
    if 3 <= len(take_ids) < SMALL:
        for role in ("test", "validation", "train"):
            if role in out.values():
                continue
            lo, hi = bounds[role]
            pool = [t for t in take_ids if list(out.values()).count(out[t]) > 1]
            if pool:
                out[min(pool, key=lambda t: min(abs(u[t] - lo), abs(u[t] - hi)))] = role
    return out
