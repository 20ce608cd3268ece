"""A tiny shard dataset written directly (speech-like features whose targets depend on them)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from capture.rigs import builtin
from dataset.schema import SHARD_VERSION, fixed_list, shard_schema
from dataset.features.stage import sha256_file


def write_tiny_shards(root, subsets=("F1", "F2"), takes_per_split=(("train", 2), ("validation", 1), ("test", 1)),
                      frames=240, seed=0, rig=None, actor=None, lpc=False):
    """shards/subset=S/split=P/part-00000.parquet with learnable targets, and its manifest.

    Faceshift's 51 by default (F* subsets record the lower face, actor F; M* the whole face, actor M). With `lpc`, an
    lpc column too (128 values per frame from the same latent motion as the MFCC).
    """
    rng = np.random.default_rng(seed)
    rig = rig or builtin("faceshift51")
    width = rig.width
    manifest = {"schema_version": SHARD_VERSION, "feature_dim": 39, "features": {}, "splits": {}, "rows": {}, "files": {},
                "subsets": {}, "rigs": {rig.name: rig.to_dict()}}
    for subset in subsets:
        lower = rig.name == "faceshift51" and subset.startswith("F")
        manifest["subsets"][subset] = {"actor": actor or subset[0], "rig": rig.name,
                                       "face_region": "lower" if lower else "full", "simulated": True}
        for split, count in takes_per_split:
            tables = []
            for i in range(count):
                take = f"{subset}/{split}-{i}"
                latent = np.cumsum(rng.normal(0, 0.3, (frames, 4)), axis=0)
                feats = (latent @ rng.normal(0, 1, (4, 39)) + rng.normal(0, 0.1, (frames, 39))).astype(np.float32)
                targets = (50 + 40 * np.tanh(latent @ rng.normal(0, 0.5, (4, width)))).astype(np.float32)
                mask = np.broadcast_to(np.array(rig.recorded("lower" if lower else "full")), (frames, width))
                extra = {"lpc": fixed_list((latent @ rng.normal(0, 0.3, (4, 128)) + rng.normal(0, 0.05, (frames, 128)))
                                           .astype(np.float32), 128, pa.float32())} if lpc else {}
                tables.append(pa.table({
                    "take": pa.array([take] * frames), "frame": pa.array(np.arange(frames)),
                    "time": pa.array(np.arange(frames) / 30.0), "mfcc": fixed_list(feats, 39, pa.float32()),
                    "blendshapes": fixed_list(targets, width, pa.float32()).cast(pa.list_(pa.float32())),
                    "mask": fixed_list(mask, width, pa.bool_()).cast(pa.list_(pa.bool_())),
                    "valid": pa.array(np.ones(frames, bool)), **extra}, schema=shard_schema(39, 128 if lpc else 0)))
                manifest["splits"].setdefault(subset, {}).setdefault(split, []).append(take)
            folder = root / f"subset={subset}" / f"split={split}"
            folder.mkdir(parents=True)
            part = folder / "part-00000.parquet"
            pq.write_table(pa.concat_tables(tables).replace_schema_metadata(None), part)
            manifest["files"][part.relative_to(root).as_posix()] = {"sha256": sha256_file(part), "bytes": part.stat().st_size}
    (root / "_manifest.json").write_text(json.dumps(manifest))
    return root


@pytest.fixture
def tiny_shards(tmp_path):
    return write_tiny_shards(tmp_path / "shards")
