"""Shards are checked when read: a truncated, edited, unlisted or missing part file, or another schema, is named."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dataset.shards.loader import load_takes
from tests.training.conftest import write_tiny_shards

PART = "subset=F1/split=train/part-00000.parquet"


@pytest.fixture
def shards(tmp_path):
    return write_tiny_shards(tmp_path / "shards", subsets=("F1", "F2"))


def test_intact_shards_load(shards):
    assert len(load_takes(shards, ["F1"], "train")) == 2


def test_truncated_part_is_named(shards):
    path = shards / PART
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(ValueError, match=r"part-00000\.parquet: sha256 differs from .*_manifest\.json: truncated or edited"):
        load_takes(shards, ["F1"], "train")
    assert len(load_takes(shards, ["F2"], "train")) == 2  # other subsets are not touched by it


def test_edited_part_of_the_same_size_is_named(shards):
    path = shards / PART
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"sha256 differs"):
        load_takes(shards, ["F1"], "train")


def test_unlisted_and_missing_parts_are_named(shards):
    extra = shards / "subset=F1" / "split=train" / "part-00001.parquet"
    extra.write_bytes((shards / PART).read_bytes())
    with pytest.raises(ValueError, match=r"part-00001\.parquet: not listed in"):
        load_takes(shards, ["F1"])
    extra.unlink()
    (shards / PART).unlink()
    with pytest.raises(ValueError, match=r"part-00000\.parquet: listed in .* but missing"):
        load_takes(shards, ["F1"], "train")


def test_newer_schema_is_refused(shards):
    manifest = json.loads((shards / "_manifest.json").read_text())
    manifest["schema_version"] = 99
    (shards / "_manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"_manifest\.json: shard schema 99, expected 4; rerun shard"):
        load_takes(shards, ["F1"], "train")


SWAP = """import os, shutil, sys
while True:
    for name in ("bad", "good"):
        shutil.copyfile(os.path.join(sys.argv[1], name), sys.argv[2] + ".tmp")
        os.replace(sys.argv[2] + ".tmp", sys.argv[2])
"""


def test_a_part_replaced_while_loading_is_never_loaded_unchecked(shards, tmp_path):
    """Another process swaps the part file between its checked content and an edited copy of the same size while
    takes load (with a cache, which must never be filled from unchecked bytes): every load returns the checked
    content or is refused for its sha256, never parsed from other bytes."""
    good = (shards / PART).read_bytes()
    bad = bytearray(good)
    for at in range(len(bad) // 8, len(bad) * 7 // 8, len(bad) // 8):  # edits in every column's pages
        bad[at] ^= 0xFF
    (tmp_path / "good").write_bytes(good)
    (tmp_path / "bad").write_bytes(bytes(bad))
    expected = load_takes(shards, ["F1"], "train")
    swapper = subprocess.Popen([sys.executable, "-c", SWAP, str(tmp_path), str(shards / PART)])
    loaded = 0
    try:
        for i in range(100):
            try:
                got = load_takes(shards, ["F1"], "train", cache=tmp_path / f"cache{i}")
            except ValueError as exc:
                if "sha256 differs" not in str(exc):
                    raise
                continue
            loaded += 1
            assert [t.take for t in got] == [t.take for t in expected]
            assert all(np.array_equal(getattr(a, n), getattr(b, n)) for a, b in zip(got, expected)
                       for n in ("features", "targets", "mask", "valid")), f"load {i}: unchecked bytes"
    finally:
        swapper.kill()
        swapper.wait()
    assert loaded  # some loads ran while the checked content was in place
