"""Cross-validation folds by take: every take of an actor's non-test takes is held out exactly once."""

from __future__ import annotations

from dataset.shards.splits import hash_unit


def take_folds(takes: list[str], k: int, seed: int = 0) -> list[list[str]]:
    """The takes dealt into min(k, len(takes)) folds in the order of a seeded hash (leave-one-take-out when few).

    The order depends only on the seed and the take ids, so a take keeps its place among the others
    whatever order they are listed in.
    """
    if k < 2:
        raise ValueError(f"tune.folds: {k} is not at least 2 (cross-validation needs a take to hold out)")
    if len(takes) < 2:
        raise ValueError(f"cross-validation needs at least 2 non-test takes, found {len(takes)}")
    ordered = sorted(set(takes), key=lambda t: (hash_unit(seed, t), t))
    n = min(k, len(ordered))
    folds: list[list[str]] = [[] for _ in range(n)]
    for i, take in enumerate(ordered):
        folds[i % n].append(take)
    return [sorted(f) for f in folds]


def without(takes: list[str], fold: list[str]) -> list[str]:
    """The takes a fold trains on: all but the fold's own."""
    held = set(fold)
    return [t for t in takes if t not in held]
