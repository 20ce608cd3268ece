"""Takes loaded through the cache are memory-mapped, and equal to takes read from the shards."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dataset.loader import ContiguousRuns, FrameWindows, load_takes
from tests.training.conftest import write_tiny_shards


def _same(a, b) -> bool:
    return [t.take for t in a] == [t.take for t in b] and all(
        np.array_equal(x.features, y.features) and np.array_equal(x.targets, y.targets) and np.array_equal(x.mask, y.mask)
        and np.array_equal(x.valid, y.valid) for x, y in zip(a, b))


def test_cached_takes_equal_the_shards_and_are_memory_mapped(tmp_path):
    shards = write_tiny_shards(tmp_path / "shards")
    plain = load_takes(shards, ["F1", "F2"], "train")
    built = load_takes(shards, ["F1", "F2"], "train", cache=tmp_path / "cache")
    again = load_takes(shards, ["F1", "F2"], "train", cache=tmp_path / "cache")
    assert len(plain) == 4 and _same(plain, built) and _same(plain, again)
    assert all(isinstance(t.padded, np.memmap) and np.shares_memory(t.features, t.padded) for t in again)
    a, b = FrameWindows(plain), FrameWindows(again)
    assert torch.equal(a.features, b.features) and torch.equal(a.targets, b.targets)
    runs_a, runs_b = ContiguousRuns(plain, 32, seed=3), ContiguousRuns(again, 32, seed=3)
    for x, y in zip(runs_a, runs_b):
        assert all(torch.equal(u, v) for u, v in zip(x, y))


def test_an_edited_shard_is_refused_even_with_a_cache(tmp_path):
    shards = write_tiny_shards(tmp_path / "shards")
    load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")
    part = next((shards / "subset=F1" / "split=train").glob("*.parquet"))
    part.write_bytes(part.read_bytes()[:-10])
    try:
        load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")
    except ValueError as exc:
        assert "sha256 differs" in str(exc)
    else:
        raise AssertionError("an edited part file was loaded from the cache")


@pytest.mark.parametrize("damage", ["delete", "truncate", "names"])
def test_a_damaged_cache_entry_is_rebuilt(tmp_path, damage):
    shards = write_tiny_shards(tmp_path / "shards")
    plain = load_takes(shards, ["F1"], "train")
    load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")
    entry = next((tmp_path / "cache" / "v1").iterdir())
    victim = entry / ("takes.json" if damage == "names" else "1.targets.npy")
    if damage == "delete":
        victim.unlink()
    else:
        victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    assert _same(plain, load_takes(shards, ["F1"], "train", cache=tmp_path / "cache"))
    again = load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")  # the rebuilt entry serves
    assert _same(plain, again) and all(isinstance(t.padded, np.memmap) for t in again)
