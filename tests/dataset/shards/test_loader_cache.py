"""Takes loaded through the cache are memory-mapped, and equal to takes read from the shards."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dataset.shards.loader import CACHE_VERSION, ContiguousRuns, FrameWindows, load_takes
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
    entry = next((tmp_path / "cache" / f"v{CACHE_VERSION}").iterdir())
    victim = entry / ("takes.json" if damage == "names" else "1.targets.npy")
    if damage == "delete":
        victim.unlink()
    else:
        victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    assert _same(plain, load_takes(shards, ["F1"], "train", cache=tmp_path / "cache"))
    again = load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")  # the rebuilt entry serves
    assert _same(plain, again) and all(isinstance(t.padded, np.memmap) for t in again)


def test_the_lpc_column_loads_alike_through_the_cache_and_is_none_without_it(tmp_path):
    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",), lpc=True)
    plain = load_takes(shards, ["F1"], "train")
    load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")
    again = load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")
    assert [t.lpc.shape for t in plain] == [(240, 128), (240, 128)] and isinstance(again[0].lpc, np.memmap)
    assert all(np.array_equal(a.lpc, b.lpc) for a, b in zip(plain, again))
    bare = write_tiny_shards(tmp_path / "bare", subsets=("F1",))
    assert [t.lpc for t in load_takes(bare, ["F1"], "train", cache=tmp_path / "cache")] == [None, None]


def test_a_cache_entry_missing_its_lpc_file_is_rebuilt(tmp_path):
    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",), lpc=True)
    plain = load_takes(shards, ["F1"], "train")
    load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")
    entry = next((tmp_path / "cache" / f"v{CACHE_VERSION}").iterdir())
    (entry / "0.lpc.npy").unlink()
    again = load_takes(shards, ["F1"], "train", cache=tmp_path / "cache")
    assert all(np.array_equal(a.lpc, b.lpc) for a, b in zip(plain, again)) and (entry / "0.lpc.npy").is_file()


def test_a_version_3_dataset_still_loads_without_lpc(tmp_path):
    import json

    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",))
    manifest = json.loads((shards / "_manifest.json").read_text())
    (shards / "_manifest.json").write_text(json.dumps({**manifest, "schema_version": 3}))
    takes = load_takes(shards, ["F1"], "train")
    assert len(takes) == 2 and takes[0].lpc is None and takes[0].features.shape == (240, 39)
