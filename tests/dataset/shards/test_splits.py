"""Splits are by take, seeded, and stable as takes are added."""

from __future__ import annotations

from dataset.shards.splits import assign


def test_adding_takes_keeps_earlier_assignments():
    takes = [f"F1/take-{i:03d}" for i in range(40)]
    before = assign(takes, 0, 0.15, 0.2)
    after = assign(takes + [f"F1/new-{i}" for i in range(10)], 0, 0.15, 0.2)
    assert all(after[t] == before[t] for t in takes)
    assert 0.1 < list(before.values()).count("test") / 40 < 0.35


def test_small_subsets_get_every_split():
    for n in (3, 4, 5):
        for seed in range(20):
            roles = assign([f"M1/t{i}" for i in range(n)], seed, 0.15, 0.2)
            assert set(roles.values()) == {"train", "validation", "test"}


def test_seed_changes_the_draw():
    takes = [f"F2/t{i}" for i in range(30)]
    assert assign(takes, 0, 0.15, 0.2) != assign(takes, 1, 0.15, 0.2)
