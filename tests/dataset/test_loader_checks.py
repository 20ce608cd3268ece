"""Shards are checked when read: a truncated, edited, unlisted or missing part file, or another schema, is named."""

from __future__ import annotations

import json

import pytest

from dataset.loader import load_takes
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
    with pytest.raises(ValueError, match=r"_manifest\.json: shard schema 99, expected 3; rerun shard"):
        load_takes(shards, ["F1"], "train")
