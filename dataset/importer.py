"""Solver exports (Faceshift-style solver.csv, Live Link Face CSV) to the canonical 51-channel table."""

from __future__ import annotations

import csv
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from .names import FACESHIFT_META, LIVELINK_META, ImportError_, map_columns
from .schema import IMPORTED, N_CHANNELS, fixed_list

_SNIFF = 1 << 16


@dataclass
class ImportOptions:
    """Limits and tolerances of the import (params.yaml `import:`)."""

    clip_tolerance: float = 5.0  # values this far outside 0-100 are clipped and counted; further is an error
    max_nan_fraction: float = 0.05  # rows with missing values are dropped up to this fraction
    max_bytes: int = 1 << 30
    livelink_timecode_fps: float = 0.0  # 0: from the timecodes (60 when frame numbers reach 30)


@dataclass
class ImportReport:
    """What the import found, written beside the table."""

    source: str
    format: str
    rows_in: int = 0
    rows_out: int = 0
    nan_rows_dropped: int = 0
    tracking_lost_rows: int = 0
    values_clipped: int = 0
    channels_present: list[str] = field(default_factory=list)
    fps_estimate: float = 0.0
    tongue_kept: bool = False


def sniff(path: Path, opts: ImportOptions) -> tuple[str, list[str]]:
    """Format ('faceshift' or 'livelink') and header of an export; ImportError_ for files that are not one."""
    size = path.stat().st_size
    if size == 0:
        raise ImportError_(f"{path}: empty file")
    if size > opts.max_bytes:
        raise ImportError_(f"{path}: {size / 1e9:.1f} GB is more than import.max_bytes ({opts.max_bytes / 1e9:.1f} GB); a take's export is normally well under 100 MB")
    with open(path, "rb") as fh:
        head = fh.read(_SNIFF)
    if b"\0" in head:
        raise ImportError_(f"{path}: binary data (NUL bytes), not a CSV export")
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:
            raise ImportError_(f"{path}: not UTF-8 text (byte {exc.start}), not a CSV export") from None
        text = head[: exc.start].decode("utf-8-sig")
    first = text.splitlines()[0] if text.splitlines() else ""
    if "\n" not in text and len(head) == _SNIFF:
        raise ImportError_(f"{path}: line 1 is longer than {_SNIFF} bytes: not a CSV export")
    header = next(csv.reader([first]))
    lower = {h.strip().lower() for h in header}
    if "timecode" in lower:
        return "livelink", header
    if "timestamp" in lower:
        return "faceshift", header
    raise ImportError_(f"{path}: line 1: no time column (expected 'timestamp' for Faceshift-style or 'Timecode' for Live Link Face)")


def parse_timecode(codes: np.ndarray, fps: float, path: Path) -> np.ndarray:
    """Seconds from `HH:MM:SS:FF.fff` timecodes (FF.fff frames at `fps`; 0 infers 30 or 60), across midnight."""
    pattern = re.compile(r"^(\d{1,2}):(\d{2}):(\d{2})[:;](\d{1,3}(?:\.\d+)?)$")
    parts = np.zeros((len(codes), 4))
    for i, code in enumerate(codes):
        m = pattern.match(code.strip()) if isinstance(code, str) else None
        if not m:
            raise ImportError_(f"{path}: line {i + 2}, column Timecode: '{code}' is not HH:MM:SS:FF.fff")
        parts[i] = [float(g) for g in m.groups()]
    if fps <= 0:
        fps = 60.0 if parts[:, 3].max() >= 30 else 30.0
    t = parts[:, 0] * 3600 + parts[:, 1] * 60 + parts[:, 2] + parts[:, 3] / fps
    wraps = np.cumsum(np.r_[0, np.diff(t) < -43200])
    return t + wraps * 86400.0


def _locate(path: Path, ncols: int, header: list[str], message: str) -> ImportError_:
    """Find the line behind a pyarrow parse error with a slow pass, for an exact one-line message."""
    with open(path, newline="", encoding="utf-8", errors="replace") as fh:
        reader = csv.reader(fh)
        next(reader, None)
        for line, row in enumerate(reader, 2):
            if len(row) != ncols:
                what = "truncated row" if len(row) < ncols else "too many fields"
                return ImportError_(f"{path}: line {line}: {what} ({len(row)} of {ncols} fields)")
            for col, cell in zip(header, row):
                if col.strip().lower() == "timecode":
                    continue
                text = cell.strip()
                if text.lower() in ("", "nan", "na"):
                    continue
                try:
                    float(text)
                except ValueError:
                    return ImportError_(f"{path}: line {line}, column {col}: '{cell[:40]}' is not a number")
    return ImportError_(f"{path}: unreadable CSV ({message.splitlines()[0][:120]})")


def read_export(path: Path, opts: ImportOptions | None = None) -> tuple[pa.Table, ImportReport]:
    """Parse and check one export; returns the canonical table and its report, or raises ImportError_."""
    opts = opts or ImportOptions()
    fmt, header = sniff(path, opts)
    meta = FACESHIFT_META if fmt == "faceshift" else LIVELINK_META
    cmap = map_columns(str(path), header, meta)
    lower = {h.strip().lower(): h for h in header}
    ncols = len(header)
    types = {h: (pa.string() if h.strip().lower() == "timecode" else pa.float64()) for h in header if h.strip()}
    try:
        reader = pacsv.open_csv(
            path,
            read_options=pacsv.ReadOptions(block_size=1 << 20, use_threads=False),
            parse_options=pacsv.ParseOptions(newlines_in_values=False),
            convert_options=pacsv.ConvertOptions(column_types=types, null_values=["", "nan", "NaN", "NA", "-nan"],
                                                 strings_can_be_null=False, include_columns=list(types)),
        )
        table = reader.read_all()
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise _locate(path, ncols, header, str(exc)) from None
    except UnicodeDecodeError:
        raise ImportError_(f"{path}: not UTF-8 text, not a CSV export") from None
    n = table.num_rows
    if n == 0:
        raise ImportError_(f"{path}: no data rows after the header")
    report = ImportReport(source=str(path), format=fmt, rows_in=n)

    # time
    if fmt == "faceshift":
        t = table.column(lower["timestamp"]).to_numpy(zero_copy_only=False).astype(np.float64)
        bad = ~np.isfinite(t)
        if bad.any():
            raise ImportError_(f"{path}: line {int(np.argmax(bad)) + 2}, column {lower['timestamp']}: missing or non-finite time")
    else:
        t = parse_timecode(table.column(lower["timecode"]).to_numpy(zero_copy_only=False), opts.livelink_timecode_fps, path)
    step = np.diff(t)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0))
        what = "duplicate" if step[i] == 0 else "earlier than the line before (timestamps must increase)"
        raise ImportError_(f"{path}: line {i + 3}, column {lower.get('timestamp', lower.get('timecode'))}: {what} time {t[i + 1]:.6f}")

    # blendshapes
    scale = 100.0 if fmt == "livelink" else 1.0
    values = np.zeros((n, N_CHANNELS), np.float64)
    present = np.zeros(N_CHANNELS, bool)
    for index, col in cmap.channel_cols.items():
        values[:, index] = table.column(col).to_numpy(zero_copy_only=False) * scale
        present[index] = True
    cols = list(cmap.channel_cols.items())
    sub = values[:, [i for i, _ in cols]]
    inf = np.isinf(sub)
    if inf.any():
        r, c = np.argwhere(inf)[0]
        raise ImportError_(f"{path}: line {r + 2}, column {cols[c][1]}: non-finite value {sub[r, c]}")
    nan_rows = np.isnan(sub).any(axis=1)
    if nan_rows.mean() > opts.max_nan_fraction:
        r = int(np.argmax(nan_rows))
        c = int(np.argmax(np.isnan(sub[r])))
        raise ImportError_(f"{path}: line {r + 2}, column {cols[c][1]}: missing value ({int(nan_rows.sum())} of {n} rows have one, over import.max_nan_fraction)")
    top = 100.0
    far = (sub < -opts.clip_tolerance) | (sub > top + opts.clip_tolerance)
    far &= ~np.isnan(sub)
    if far.any():
        r, c = np.argwhere(far)[0]
        raw = sub[r, c] / scale
        rng = "0-1" if fmt == "livelink" else "0-100"
        raise ImportError_(f"{path}: line {r + 2}, column {cols[c][1]}: value {raw:g} is outside the {rng} scale")
    clipped = ((sub < 0) | (sub > top)) & ~np.isnan(sub)
    report.values_clipped = int(clipped.sum())
    values = np.clip(values, 0, 100)

    # frame, tracking, head
    if fmt == "faceshift":
        frame = table.column(lower["frame"]).to_numpy(zero_copy_only=False) if "frame" in lower else np.arange(n, dtype=float)
        if np.isnan(frame).any() or (frame != np.round(frame)).any():
            r = int(np.argmax(np.isnan(frame) | (frame != np.round(frame))))
            raise ImportError_(f"{path}: line {r + 2}, column frame: not a whole frame number")
        tracking = table.column(lower["tracking"]).to_numpy(zero_copy_only=False) if "tracking" in lower else np.ones(n)
        bad = ~np.isin(tracking, (0, 1))
        if bad.any():
            raise ImportError_(f"{path}: line {int(np.argmax(bad)) + 2}, column tracking: expected 0 or 1")
        head_cols = [lower.get(h) for h in ("head_rx", "head_ry", "head_rz", "head_tx", "head_ty", "head_tz")]
    else:
        frame = np.arange(n, dtype=float)
        tracking = np.ones(n)
        head_cols = [lower.get(h) for h in ("headpitch", "headyaw", "headroll")] + [None, None, None]
    head = None
    if all(c is not None for c in head_cols[:3]):
        head = np.zeros((n, 6), np.float32)
        for j, c in enumerate(head_cols):
            if c is not None:
                head[:, j] = np.nan_to_num(table.column(c).to_numpy(zero_copy_only=False))
        if fmt == "livelink":
            head[:, :3] *= 180.0 / np.pi  # Live Link head angles are radians

    keep = ~nan_rows
    report.nan_rows_dropped = int(nan_rows.sum())
    report.tracking_lost_rows = int((tracking[keep] == 0).sum())
    report.rows_out = int(keep.sum())
    report.channels_present = [c for i, c in enumerate(_names()) if present[i]]
    report.fps_estimate = round(float(1 / np.median(step)), 3) if len(step) else 0.0
    tongue = None
    if cmap.tongue_col is not None:
        tongue = table.column(cmap.tongue_col).to_numpy(zero_copy_only=False)[keep] * scale
        report.tongue_kept = True
    mask = np.broadcast_to(present, (int(keep.sum()), N_CHANNELS))
    out = pa.table(
        {
            "time": pa.array(t[keep], pa.float64()),
            "frame": pa.array(frame[keep].astype(np.int64)),
            "tracking": pa.array(tracking[keep] == 1),
            "values": fixed_list(values[keep].astype(np.float32), N_CHANNELS, pa.float32()),
            "mask": fixed_list(mask, N_CHANNELS, pa.bool_()),
            "head": fixed_list(head[keep], 6, pa.float32()) if head is not None else pa.nulls(int(keep.sum()), pa.list_(pa.float32(), 6)),
            "tongue": pa.array(tongue, pa.float32()) if tongue is not None else pa.nulls(int(keep.sum()), pa.float32()),
        },
        schema=IMPORTED,
    )
    return out, report


def _names() -> list[str]:
    from capture.channels import names

    return names()


def report_json(report: ImportReport) -> str:
    """The report as JSON text."""
    import json

    return json.dumps(asdict(report), indent=2) + "\n"


def run(params: dict, ctx) -> None:
    """Pipeline stage: import the take's solver export into `imported/<item>/`."""
    import pyarrow.parquet as pq

    from capture.session import Session

    take = ctx.deps[0]
    session = Session.read(take)
    opts = ImportOptions(**(params.get("import") or {}))
    table, report = read_export(take / session.solver, opts)
    out = ctx.outs[0]
    pq.write_table(table, out / "blendshapes.parquet", compression="zstd")
    (out / "import_report.json").write_text(report_json(report), encoding="utf-8")
    ctx.log.info("imported %s: %d rows (%d dropped), %d clipped", take, report.rows_out, report.nan_rows_dropped,
                 report.values_clipped)

