"""Train / validation / test by take, never by frame: a take's split is a hash of its id, stable as takes are added."""

from __future__ import annotations

import hashlib

SPLITS = ("train", "validation", "test")


def hash_unit(seed: int, take_id: str) -> float:
    """A take's position in [0, 1), fixed by seed and id."""
    digest = hashlib.sha256(f"{seed}:{take_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2 ** 64


def assign(take_ids: list[str], seed: int, validation: float, test: float) -> dict[str, str]:
    """Split of each take of one subset.

    By hash: test below `test`, validation below `test + validation`, train above. A subset of three or
    more takes that the hash leaves without a test (or validation) take gives that role to its take
    nearest the threshold, so that every such subset is scored; that one choice can move when takes
    are added to a very small subset, never otherwise.
    """
    u = {t: hash_unit(seed, t) for t in take_ids}
    out = {t: "test" if v < test else "validation" if v < test + validation else "train" for t, v in u.items()}
    if len(take_ids) >= 3:
        for role in ("test", "validation"):
            if role not in out.values():
                pool = [t for t in take_ids if out[t] == "train"]
                if pool:
                    out[min(pool, key=lambda t: u[t])] = role
    return out
