"""The `features` stage (MFCC + targets per take) and the `shard` stage (Hive-partitioned Parquet + manifest)."""

from __future__ import annotations

import hashlib
import json
from collections import defaultdict
from dataclasses import asdict
from pathlib import Path

import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from capture.session import Session

from . import splits as S
from .audio import read_mono
from .features import FeatureParams, mfcc
from .schema import ALIGNED, SHARD_VERSION, check, fixed_list, shard_schema
from .sync import SAMPLE_RATE, SAMPLES_PER_FRAME

FEATURES_FILE = "frames.parquet"
# '_' keeps plain readers (pandas, pyarrow, DuckDB globbing *.parquet) from taking the manifest for data
MANIFEST = "_manifest.json"


def take_features(aligned: Path, take_id: str, p: FeatureParams) -> pa.Table:
    """One take's shard rows: MFCC of its aligned audio beside its aligned targets."""
    path = aligned / "frames.parquet"
    frames = pq.read_table(path)
    check(frames, ALIGNED, str(path))
    audio, rate = read_mono(aligned / "audio.wav")
    if rate != SAMPLE_RATE:
        raise ValueError(f"{aligned / 'audio.wav'}: {rate} Hz, expected {SAMPLE_RATE} (rerun align)")
    k = frames.num_rows
    if len(audio) != k * SAMPLES_PER_FRAME:
        raise ValueError(f"{aligned}: audio has {len(audio)} samples for {k} frames (rerun align)")
    feats = mfcc(audio, k, p)
    return pa.table(
        {
            "take": pa.array([take_id] * k, pa.string()),
            "frame": frames.column("frame"),
            "time": frames.column("time"),
            "mfcc": fixed_list(feats, p.dim, pa.float32()),
            "blendshapes": frames.column("values"),
            "mask": frames.column("mask"),
            "valid": frames.column("valid"),
        },
        schema=shard_schema(p.dim),
    )


def run_features(params: dict, ctx) -> None:
    """Pipeline stage: features of one take (deps: raw session folder, aligned folder)."""
    p = FeatureParams(**(params.get("features") or {}))
    raw, aligned = ctx.deps[0], ctx.deps[1]
    session = Session.read(raw)
    table = take_features(aligned, f"{session.subset}/{session.take_id}", p)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), b"a2f.subset": session.subset.encode(),
                                           b"a2f.face_region": session.face_region.encode()})
    pq.write_table(table, ctx.outs[0] / FEATURES_FILE, compression="zstd", row_group_size=1 << 16)
    ctx.log.info("features %s: %d frames x %d", ctx.item, table.num_rows, p.dim)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def build_shards(features_root: Path, out: Path, split_params: dict, feature_params: FeatureParams,
                 progress=None) -> dict:
    """Write the Hive-partitioned dataset `out/subset=S/split=P/part-*.parquet` and return its manifest."""
    files = sorted(features_root.glob(f"*/*/{FEATURES_FILE}"))
    by_subset: dict[str, list[tuple[str, Path]]] = defaultdict(list)
    for f in files:
        meta = pq.read_schema(f).metadata or {}
        subset = meta.get(b"a2f.subset", f.parent.parent.name.encode()).decode()
        by_subset[subset].append((f"{f.parent.parent.name}/{f.parent.name}", f))
    seed = int(split_params.get("seed", 0))
    manifest: dict = {"schema_version": SHARD_VERSION, "features": asdict(feature_params), "feature_dim": feature_params.dim,
                      "splits": {}, "rows": {}, "files": {}, "split_params": split_params}
    tables = []
    for subset in sorted(by_subset):
        takes = by_subset[subset]
        roles = S.assign([t for t, _ in takes], seed, float(split_params.get("validation", 0.15)),
                         float(split_params.get("test", 0.15)))
        for take, f in takes:
            t = pq.read_table(f)
            role = roles[take]
            manifest["splits"].setdefault(subset, {}).setdefault(role, []).append(take)
            manifest["rows"].setdefault(subset, {}).setdefault(role, 0)
            manifest["rows"][subset][role] += t.num_rows
            t = t.append_column("subset", pa.array([subset] * t.num_rows, pa.string()))
            t = t.append_column("split", pa.array([role] * t.num_rows, pa.string()))
            tables.append(t.replace_schema_metadata(None))
        if progress:
            progress(subset)
    if not tables:
        (out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        return manifest
    table = pa.concat_tables(tables)
    part = ds.partitioning(pa.schema([("subset", pa.string()), ("split", pa.string())]), flavor="hive")
    ds.write_dataset(table, out, format="parquet", partitioning=part, basename_template="part-{i}.parquet",
                     max_rows_per_group=1 << 16, min_rows_per_group=1 << 14, max_rows_per_file=1 << 22,
                     existing_data_behavior="overwrite_or_ignore",
                     file_options=ds.ParquetFileFormat().make_write_options(compression="zstd"))
    for f in sorted(out.rglob("part-*.parquet")):  # pyarrow numbers parts without padding: part-0 -> part-00000
        f.rename(f.with_name(f"part-{int(f.stem.split('-')[1]):05d}.parquet"))
    for f in sorted(out.rglob("*.parquet")):
        rel = f.relative_to(out).as_posix()
        manifest["files"][rel] = {"sha256": _sha256(f), "bytes": f.stat().st_size, "rows": pq.read_metadata(f).num_rows}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return manifest


def run_shards(params: dict, ctx) -> None:
    """Pipeline stage: every take's features into one Parquet dataset with a manifest."""
    p = FeatureParams(**(params.get("features") or {}))
    manifest = build_shards(ctx.deps[0], ctx.outs[0], params.get("split") or {}, p)
    total = sum(sum(v.values()) for v in manifest["rows"].values())
    ctx.log.info("shards: %d rows in %d files", total, len(manifest["files"]))

