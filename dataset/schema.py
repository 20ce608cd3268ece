"""Arrow schemas of the tables that cross stage boundaries, versioned, defined once here."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa

from capture.rigs import Rig


IMPORTED_VERSION = 2  # 2: width and channel names from the take's rig (v1: Faceshift's 51)
ALIGNED_VERSION = 2
SHARD_VERSION = 4  # 2: variable-width targets, rig and actor per subset in the manifest; 3: one file per take;
# 4: an optional `lpc` column (features.lpc), FACEGOOD-style LPC per frame; v3 datasets still load (without it)
SHARD_VERSIONS_READ = (3, 4)


def _meta(kind: str, version: int, rig: Rig | None) -> dict[str, str]:
    meta = {"a2f.table": kind, "a2f.version": str(version)}
    if rig is not None:
        meta["a2f.rig"] = json.dumps(rig.to_dict())
    return meta


def imported_schema(rig: Rig) -> pa.Schema:
    """An import's table: one row per solver frame, the rig's channels in rig order."""
    n = rig.width
    return pa.schema(
        [
            pa.field("time", pa.float64(), nullable=False),  # seconds on the capture clock
            pa.field("frame", pa.int64(), nullable=False),  # camera sequence number (row number when the export has none)
            pa.field("tracking", pa.bool_(), nullable=False),
            pa.field("values", pa.list_(pa.float32(), n), nullable=False),  # rig order, 0-100
            pa.field("mask", pa.list_(pa.bool_(), n), nullable=False),  # channel recorded and finite in this row
            pa.field("head", pa.list_(pa.float32(), 6)),  # rx, ry, rz (deg), tx, ty, tz; null when not exported
            pa.field("tongue", pa.float32()),  # ARKit tongueOut when the rig has no such channel (Faceshift's 51)
        ],
        metadata=_meta("imported", IMPORTED_VERSION, rig),
    )


def aligned_schema(rig: Rig) -> pa.Schema:
    """An aligned take: one row per frame of the exact 30 FPS grid."""
    n = rig.width
    return pa.schema(
        [
            pa.field("frame", pa.int64(), nullable=False),  # grid index k: owns audio samples [1470k, 1470(k+1))
            pa.field("time", pa.float64(), nullable=False),  # capture-clock time of grid frame k
            pa.field("values", pa.list_(pa.float32(), n), nullable=False),
            pa.field("mask", pa.list_(pa.bool_(), n), nullable=False),  # recorded channels
            pa.field("valid", pa.bool_(), nullable=False),  # tracked, or interpolated across a short gap
            pa.field("interpolated", pa.bool_(), nullable=False),
        ],
        metadata=_meta("aligned", ALIGNED_VERSION, rig),
    )


IMPORTED = pa.schema([], metadata=_meta("imported", IMPORTED_VERSION, None))  # kind and version, for check()
ALIGNED = pa.schema([], metadata=_meta("aligned", ALIGNED_VERSION, None))


def shard_schema(n_features: int, lpc_dim: int = 0) -> pa.Schema:
    """One row per video frame: features, targets and masks of one take (targets as wide as the subset's rig); with
    `lpc_dim`, the frame's LPC features too, that many values."""
    fields = [
        pa.field("take", pa.string(), nullable=False),
        pa.field("frame", pa.int64(), nullable=False),
        pa.field("time", pa.float64(), nullable=False),
        pa.field("mfcc", pa.list_(pa.float32(), n_features), nullable=False),
        pa.field("blendshapes", pa.list_(pa.float32()), nullable=False),  # 0-100, the subset's rig order
        pa.field("mask", pa.list_(pa.bool_()), nullable=False),
        pa.field("valid", pa.bool_(), nullable=False),
    ]
    if lpc_dim:
        fields.append(pa.field("lpc", pa.list_(pa.float32(), lpc_dim), nullable=False))  # dataset/features/lpc.py's layout
    return pa.schema(fields, metadata={"a2f.table": "shard", "a2f.version": str(SHARD_VERSION)})


def rig_of(table: pa.Table, path: str) -> Rig:
    """The rig recorded in a table's metadata."""
    raw = (table.schema.metadata or {}).get(b"a2f.rig")
    if raw is None:
        raise ValueError(f"{path}: no rig recorded; rerun the stage that writes it")
    return Rig.from_dict(json.loads(raw), path)


def matrix(column: pa.ChunkedArray, width: int, dtype) -> np.ndarray:
    """(rows, width) owned copy of a list column."""
    return np.array(column.combine_chunks().flatten(), dtype=dtype).reshape(-1, width)


def fixed_list(values, width: int, typ: pa.DataType) -> pa.FixedSizeListArray:
    """A fixed-size list column from a (rows, width) numpy array, without copying per row."""
    flat = pa.array(np.ascontiguousarray(values).reshape(-1), type=typ)
    return pa.FixedSizeListArray.from_arrays(flat, width)


def check(table: pa.Table, schema: pa.Schema, path: str) -> None:
    """Raise ValueError naming the file when a table is not of the expected kind and version."""
    meta = table.schema.metadata or {}
    want = schema.metadata
    got = (meta.get(b"a2f.table", b"?").decode(), meta.get(b"a2f.version", b"?").decode())
    if got != (want[b"a2f.table"].decode(), want[b"a2f.version"].decode()):
        raise ValueError(f"{path}: a2f table {got[0]} v{got[1]}, expected {want[b'a2f.table'].decode()} v{want[b'a2f.version'].decode()}; rerun the stage that writes it")
