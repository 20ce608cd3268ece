"""The `features` stage: per take, the MFCC (and with `features.lpc` the LPC) of its aligned audio beside its aligned
targets, in one Parquet file with the take's record in its metadata."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from capture.rigs import Rig
from capture.session import Session

from dataset.audio import read_mono
from dataset.features.lpc import LPC_DIM, lpc_frames
from dataset.features.mfcc import FeatureParams, mfcc
from dataset.rates import SAMPLE_RATE, SAMPLES_PER_FRAME
from dataset.schema import ALIGNED, check, fixed_list, rig_of, shard_schema

FEATURES_FILE = "frames.parquet"
FEATURES_SHA = "frames.sha256"  # the features file's sha256, written beside it: shards list it without rereading
TAKE_META = b"a2f.take"  # the take's subset, actor, face region, pinned split and rig, in its features file


def take_features(aligned: Path, take_id: str, p: FeatureParams) -> tuple[pa.Table, Rig]:
    """One take's shard rows (MFCC, and LPC with features.lpc, of its aligned audio beside its aligned targets) and its rig."""
    path = aligned / "frames.parquet"
    frames = pq.ParquetFile(path).read()  # one file: no pyarrow.dataset import
    check(frames, ALIGNED, str(path))
    rig = rig_of(frames, str(path))
    audio, rate = read_mono(aligned / "audio.wav")
    if rate != SAMPLE_RATE:
        raise ValueError(f"{aligned / 'audio.wav'}: {rate} Hz, expected {SAMPLE_RATE} (rerun align)")
    k = frames.num_rows
    if len(audio) != k * SAMPLES_PER_FRAME:
        raise ValueError(f"{aligned}: audio has {len(audio)} samples for {k} frames (rerun align)")
    feats = mfcc(audio, k, p)
    schema = shard_schema(p.dim, LPC_DIM if p.lpc else 0)
    columns = {
        "take": pa.array([take_id] * k, pa.string()),
        "frame": frames.column("frame"),
        "time": frames.column("time"),
        "mfcc": fixed_list(feats, p.dim, pa.float32()),
        "blendshapes": frames.column("values").cast(schema.field("blendshapes").type),
        "mask": frames.column("mask").cast(schema.field("mask").type),
        "valid": frames.column("valid"),
    }
    if p.lpc:
        columns["lpc"] = fixed_list(lpc_frames(audio, k), LPC_DIM, pa.float32())
    return pa.table(columns, schema=schema), rig


def run_features(params: dict, ctx) -> None:
    """Pipeline stage: features of one take (deps: raw session folder, aligned folder)."""
    p = FeatureParams(**(params.get("features") or {}))
    raw, aligned = ctx.deps[0], ctx.deps[1]
    session = Session.read(raw)
    table, rig = take_features(aligned, f"{session.subset}/{session.take_id}", p)
    info = {"subset": session.subset, "actor": session.actor_id, "face_region": session.face_region,
            "split": session.split or "", "simulated": (raw / "truth.json").is_file(), "rig": rig.to_dict()}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), TAKE_META: json.dumps(info).encode()})
    pq.write_table(table, ctx.outs[0] / FEATURES_FILE, compression="zstd", row_group_size=1 << 16)
    (ctx.outs[0] / FEATURES_SHA).write_text(sha256_file(ctx.outs[0] / FEATURES_FILE) + "\n", encoding="utf-8")
    ctx.log.info("features %s: %d frames x %d%s, %s rig %s", ctx.item, table.num_rows, p.dim,
                 f" + {LPC_DIM} LPC" if p.lpc else "", session.face_region, rig.name)


def sha256_file(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()
