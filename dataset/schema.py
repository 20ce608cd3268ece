"""Arrow schemas of the tables that cross stage boundaries, versioned, defined once here."""

from __future__ import annotations

import pyarrow as pa

N_CHANNELS = 51
IMPORTED_VERSION = 1
ALIGNED_VERSION = 1
SHARD_VERSION = 1

IMPORTED = pa.schema(
    [
        pa.field("time", pa.float64(), nullable=False),  # seconds on the capture clock
        pa.field("frame", pa.int64(), nullable=False),  # camera sequence number (row number when the export has none)
        pa.field("tracking", pa.bool_(), nullable=False),
        pa.field("values", pa.list_(pa.float32(), N_CHANNELS), nullable=False),  # canonical order, 0-100
        pa.field("mask", pa.list_(pa.bool_(), N_CHANNELS), nullable=False),  # channel recorded and finite in this row
        pa.field("head", pa.list_(pa.float32(), 6)),  # rx, ry, rz (deg), tx, ty, tz; null when not exported
        pa.field("tongue", pa.float32()),  # ARKit tongueOut, kept aside (not one of the 51)
    ],
    metadata={"a2f.table": "imported", "a2f.version": str(IMPORTED_VERSION)},
)

ALIGNED = pa.schema(
    [
        pa.field("frame", pa.int64(), nullable=False),  # grid index k: owns audio samples [1470k, 1470(k+1))
        pa.field("time", pa.float64(), nullable=False),  # capture-clock time of grid frame k
        pa.field("values", pa.list_(pa.float32(), N_CHANNELS), nullable=False),
        pa.field("mask", pa.list_(pa.bool_(), N_CHANNELS), nullable=False),  # recorded channels
        pa.field("valid", pa.bool_(), nullable=False),  # tracked, or interpolated across a short gap
        pa.field("interpolated", pa.bool_(), nullable=False),
    ],
    metadata={"a2f.table": "aligned", "a2f.version": str(ALIGNED_VERSION)},
)


def shard_schema(n_features: int) -> pa.Schema:
    """One row per video frame: features, targets and masks of one take."""
    return pa.schema(
        [
            pa.field("take", pa.string(), nullable=False),
            pa.field("frame", pa.int64(), nullable=False),
            pa.field("time", pa.float64(), nullable=False),
            pa.field("mfcc", pa.list_(pa.float32(), n_features), nullable=False),
            pa.field("blendshapes", pa.list_(pa.float32(), N_CHANNELS), nullable=False),
            pa.field("mask", pa.list_(pa.bool_(), N_CHANNELS), nullable=False),
            pa.field("valid", pa.bool_(), nullable=False),
        ],
        metadata={"a2f.table": "shard", "a2f.version": str(SHARD_VERSION)},
    )


def fixed_list(values, width: int, typ: pa.DataType) -> pa.FixedSizeListArray:
    """A fixed-size list column from a (rows, width) numpy array, without copying per row."""
    import numpy as np

    flat = pa.array(np.ascontiguousarray(values).reshape(-1), type=typ)
    return pa.FixedSizeListArray.from_arrays(flat, width)


def check(table: pa.Table, schema: pa.Schema, path: str) -> None:
    """Raise ValueError naming the file when a table is not of the expected kind and version."""
    meta = table.schema.metadata or {}
    want = schema.metadata
    got = (meta.get(b"a2f.table", b"?").decode(), meta.get(b"a2f.version", b"?").decode())
    if got != (want[b"a2f.table"].decode(), want[b"a2f.version"].decode()):
        raise ValueError(f"{path}: a2f table {got[0]} v{got[1]}, expected {want[b'a2f.table'].decode()} v{want[b'a2f.version'].decode()}; rerun the stage that writes it")
