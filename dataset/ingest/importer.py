"""Solver exports (Faceshift-style CSV, Live Link Face CSV, a names list + frames x channels matrix) to a rig-ordered table."""

from __future__ import annotations

import codecs
import csv
import re
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from capture.livelink_proto import unwrap_days
from capture.rigs import Rig, builtin
from dag.errors import show

from dataset.ingest.duration import AudioLength
from dataset.ingest.matrix import MATRIX_SUFFIXES, read_matrix
from dataset.ingest.names import FACESHIFT_META, LIVELINK_META, ImportError_, map_columns
from dataset.schema import fixed_list, imported_schema

_SNIFF = 1 << 16
MAX_EXPORT_FPS = 240  # rows per second of audio a timestamped CSV may hold, counted before it is parsed
EXTRA_COLUMNS = 16  # columns a CSV may have beyond its rig's channels and its format's own (blank, unused)
NAMES_FILE = "solver_names.npy"  # the names half of a .npy pair export, beside solver.npy in a take folder


@dataclass
class ImportOptions:
    """Limits and tolerances of the import (params.yaml `import:`)."""

    clip_tolerance: float = 5.0  # values this far outside 0-100 are clipped and counted; further is an error
    max_nan_fraction: float = 0.05  # rows with missing values are dropped up to this fraction
    max_bytes: int = 1 << 30
    livelink_timecode_fps: float = 0.0  # 0: told from the timecodes' frame numbers (timecode_rate)
    max_duration_gap_s: float = 5.0  # an export's length and its audio's may differ by this much, or by
    max_duration_gap: float = 0.1  # this fraction of the shorter of the two, whichever is larger


@dataclass
class ImportReport:
    """What the import found, written beside the table."""

    source: str
    format: str  # faceshift | livelink | matrix
    rig: str = "faceshift51"
    rows_in: int = 0
    rows_out: int = 0
    nan_rows_dropped: int = 0
    tracking_lost_rows: int = 0
    values_clipped: int = 0
    channels_present: list[str] = field(default_factory=list)
    fps_estimate: float = 0.0
    tongue_kept: bool = False
    audio_seconds: float = 0.0  # the audio's length from its header, as checked against the export (0: not checked)


def options(params: dict | None, source: str = "params.yaml") -> ImportOptions:
    """The import's options from a params tree's `import:` block (the stage's and every command's); ImportError_
    naming `source` and the key for a block that is not a mapping of known keys."""
    block = (params or {}).get("import") or {}
    if not isinstance(block, dict):
        raise ImportError_(f"{source}: key 'import': expected a mapping")
    known = set(ImportOptions.__dataclass_fields__)
    unknown = sorted(str(k) for k in block if k not in known)
    if unknown:
        raise ImportError_(f"{source}: key 'import.{show(unknown[0])}': unknown (known: {', '.join(sorted(known))})")
    return ImportOptions(**block)


def workspace_options(root: Path) -> ImportOptions:
    """The import's options of a workspace: its params.yaml `import:` block (read bounded), defaults without one."""
    from dataset.catalog import read_mapping

    path = root / "params.yaml"
    return options(read_mapping(path), str(path))


def copy_bounded(src: Path, dst: Path, limit: int, shown: Path | None = None) -> str:
    """Copy at most `limit` bytes of `src` to a new `dst` (read once, the copy is what is checked and kept);
    ImportError_ naming `shown` (or `src`) when it holds more. The SHA-256 of the bytes copied, in hex."""
    import hashlib

    done, digest = 0, hashlib.sha256()
    with open(src, "rb") as fin, open(dst, "xb") as fout:
        while block := fin.read(min(1 << 20, limit + 1 - done)):
            done += len(block)
            if done > limit:
                raise ImportError_(f"{shown or src}: more than import.max_bytes ({limit / 1e9:.1f} GB)")
            fout.write(block)
            digest.update(block)
    return digest.hexdigest()


def sniff(path: Path, opts: ImportOptions, matrix_ok: bool = False) -> tuple[str, list[str]]:
    """Format ('faceshift', 'livelink', or 'matrix' when `matrix_ok`) and header of a CSV export."""
    size = path.stat().st_size
    if size == 0:
        raise ImportError_(f"{path}: empty file")
    if size > opts.max_bytes:
        raise ImportError_(f"{path}: {size / 1e9:.1f} GB is more than import.max_bytes ({opts.max_bytes / 1e9:.1f} GB); a take's export is normally well under 100 MB")
    with open(path, "rb") as fh:
        head = fh.read(_SNIFF)
    if b"\0" in head:
        raise ImportError_(f"{path}: binary data (NUL bytes), not a CSV export")
    try:  # not final: a character cut by the end of the sniffed block is left for later, not an error
        text = codecs.getincrementaldecoder("utf-8-sig")().decode(head, final=len(head) < _SNIFF)
    except UnicodeDecodeError as exc:
        raise ImportError_(f"{path}: not UTF-8 text (byte {exc.start}), not a CSV export") from None
    first = text.splitlines()[0] if text.splitlines() else ""
    if "\n" not in text and len(head) == _SNIFF:
        raise ImportError_(f"{path}: line 1 is longer than {_SNIFF} bytes: not a CSV export")
    header = next(csv.reader([first]))
    lower = {h.strip().lower() for h in header}
    if "timecode" in lower:
        return "livelink", header
    if "timestamp" in lower:
        return "faceshift", header
    if matrix_ok:
        return "matrix", header
    raise ImportError_(f"{path}: line 1: no time column (expected 'timestamp' for Faceshift-style or 'Timecode' for Live Link Face)")


TIMECODE_RATES = (24, 25, 30, 48, 50, 60)  # frames a second of the standard timecodes (29.97/59.94 count as 30/60)


def timecode_fields(codes: np.ndarray, path: Path) -> np.ndarray:
    """Hours, minutes, seconds and FF.fff of `HH:MM:SS:FF.fff` timecodes, one row each; ImportError_ naming the line."""
    pattern = re.compile(r"^(\d{1,2}):(\d{2}):(\d{2})[:;](\d{1,3}(?:\.\d+)?)$")
    parts = np.zeros((len(codes), 4))
    for i, code in enumerate(codes):
        m = pattern.match(code.strip()) if isinstance(code, str) else None
        if not m:
            raise ImportError_(f"{path}: line {i + 2}, column Timecode: '{code}' is not HH:MM:SS:FF.fff")
        parts[i] = [float(g) for g in m.groups()]
    return parts


def timecode_rate(parts: np.ndarray, fps: float, path: Path) -> float:
    """The frame rate of the timecodes' FF field: `fps` when set, else the smallest standard rate above the largest
    FF, trusted only once FF wraps into a next second; ImportError_ naming `path` when it cannot be told."""
    if fps > 0:
        return float(fps)
    fix = "set import.livelink_timecode_fps to the take's timecode rate"
    ff, sec = parts[:, 3], parts[:, 0] * 3600 + parts[:, 1] * 60 + parts[:, 2]
    if not ((np.diff(sec) != 0) & (np.diff(ff) < 0)).any():
        raise ImportError_(f"{path}: column Timecode: cannot tell the timecodes' frame rate: their frame "
                           f"numbers never wrap into a next second (a take under a second); {fix}")
    top = float(ff.max())
    rate = next((r for r in TIMECODE_RATES if r > top), None)
    same = (np.diff(sec) == 0) & (np.diff(ff) > 0)
    step = float(np.median(np.diff(ff)[same])) if same.any() else 1.0
    if rate is None or top + 1.5 * step < rate:  # a second's last frame sits within a step of the rate
        raise ImportError_(f"{path}: column Timecode: cannot tell the timecodes' frame rate: their frame "
                           f"numbers reach {top:g}, unlike any of {', '.join(map(str, TIMECODE_RATES))} fps; {fix}")
    return float(rate)


def parse_timecode(codes: np.ndarray, fps: float, path: Path) -> np.ndarray:
    """Seconds from `HH:MM:SS:FF.fff` timecodes (FF.fff frames at `fps`), across midnight; `fps` 0 reads them at 30 or
    60, the live capture's rates, from the frame numbers (import tells the rate with timecode_rate)."""
    parts = timecode_fields(codes, path)
    if fps <= 0:
        fps = 60.0 if parts[:, 3].max() >= 30 else 30.0
    return timecode_seconds(parts, fps)


def timecode_seconds(parts: np.ndarray, fps: float) -> np.ndarray:
    """Seconds of timecode fields (timecode_fields) at `fps` frames a second, run on across midnight."""
    return unwrap_days(parts[:, 0] * 3600 + parts[:, 1] * 60 + parts[:, 2] + parts[:, 3] / fps)


def _locate(path: Path, ncols: int, header: list[str], message: str) -> ImportError_:
    """Find the line behind a pyarrow parse error with a slow pass, for an exact one-line message."""
    with open(path, newline="", encoding="utf-8", errors="replace") as fh:
        fh.readline(_SNIFF + 1)  # the header, under _SNIFF bytes (sniff checked it)
        line = 1
        while raw := fh.readline(_SNIFF + 1):  # physical lines, as the fast reader sees them (no newlines in values)
            line += 1
            if len(raw) > _SNIFF:  # read no further: a row of an export is a few kB
                return ImportError_(f"{path}: line {line} is longer than {_SNIFF} characters: not a row of an export")
            row = next(csv.reader([raw.rstrip("\r\n")]), [])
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
                    return ImportError_(f"{path}: line {line}, column {col}: {show(cell)} is not a number")
    return ImportError_(f"{path}: unreadable CSV ({message.splitlines()[0][:120]})")


def read_export(path: Path, opts: ImportOptions | None = None, rig: Rig | None = None, fps: float | None = None,
                names_path: Path | None = None, face_region: str = "full", audio: Path | None = None,
                audio_start: float | None = None, audio_offset_s: float = 0.0) -> tuple[pa.Table, ImportReport]:
    """Parse and check one export for `rig` (default faceshift51); the table (values 0-100) and its report.

    With `audio`, the export's size is bounded by the audio's length (from its header) before it is decoded,
    and the two must agree within import.max_duration_gap_s / import.max_duration_gap once the audio is placed:
    its first sample at `audio_start` on the export's clock, or `audio_offset_s` after the export's first frame.
    """
    opts = opts or ImportOptions()
    rig = rig or builtin("faceshift51")
    region = rig.recorded(face_region)
    length = None if audio is None else AudioLength.of(audio, opts.max_duration_gap_s, opts.max_duration_gap,
                                                       audio_start, audio_offset_s)
    locked = None if length is None else replace(length, start_s=None, offset_s=0.0)  # frames from its first sample
    if path.suffix.lower() in MATRIX_SUFFIXES:
        return _read_matrix(path, rig, opts, fps, names_path, region, locked)
    fmt, header = sniff(path, opts, matrix_ok=fps is not None)
    if fmt == "matrix":
        return _read_matrix(path, rig, opts, fps, names_path, region, locked)
    meta = FACESHIFT_META if fmt == "faceshift" else LIVELINK_META
    _check_width(path, header, rig, meta)
    cmap = map_columns(str(path), header, meta, rig)
    if length is not None:
        length.check_rows(path, MAX_EXPORT_FPS)
    table = _read_csv(path, header)
    n = table.num_rows
    lower = {h.strip().lower(): h for h in header}
    t = _times(path, table, fmt, lower, opts)
    if length is not None:
        length.check(path, float(t[-1] - t[0]) + (float(np.median(np.diff(t))) if n > 1 else 0.0), f"its {n} rows",
                     float(t[0]))
    scale = 100.0 if fmt == "livelink" else 1.0  # Live Link writes 0-1, Faceshift-style 0-100
    cols = list(cmap.channel_cols.items())
    sub = np.stack([table.column(c).to_numpy(zero_copy_only=False) for _, c in cols], axis=1) * scale
    nan_rows = _nan_rows(sub, lambda r, c: f"{path}: line {r + 2}, column {cols[c][1]}", opts)
    clipped = _check_range(sub, 100.0 / scale, lambda r, c: f"{path}: line {r + 2}, column {cols[c][1]}", opts)
    frame, tracking, head = _rig_columns(path, table, fmt, lower, n)
    keep = ~nan_rows
    report = ImportReport(source=path.name, format=fmt, rig=rig.name, rows_in=n, rows_out=int(keep.sum()),
                          nan_rows_dropped=int(nan_rows.sum()), tracking_lost_rows=int((tracking[keep] == 0).sum()),
                          values_clipped=clipped, fps_estimate=_fps(t), audio_seconds=length.seconds if length else 0.0)
    tongue = None
    if cmap.tongue_col is not None:
        tongue = table.column(cmap.tongue_col).to_numpy(zero_copy_only=False)[keep] * scale
        report.tongue_kept = True
    return _table(rig, [i for i, _ in cols], sub[keep], t[keep], frame[keep], tracking[keep] == 1,
                  None if head is None else head[keep], tongue, report, region)


def _check_width(path: Path, header: list[str], rig: Rig, meta: set[str]) -> None:
    """ImportError_ for a header wider than the rig's channels, the format's own columns and EXTRA_COLUMNS."""
    limit = rig.width + len(meta) + 1 + EXTRA_COLUMNS  # + 1: a tongue column kept aside
    if len(header) > limit:
        raise ImportError_(f"{path}: line 1: {len(header)} columns, more than the {limit} that rig {rig.name}'s "
                           f"{rig.width} channels and the format's {len(meta)} other columns allow")


def _read_csv(path: Path, header: list[str]) -> pa.Table:
    """The CSV's columns as float64 (Timecode as text), or ImportError_ naming the first bad line."""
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
        raise _locate(path, len(header), header, str(exc)) from None
    except UnicodeDecodeError:
        raise ImportError_(f"{path}: not UTF-8 text, not a CSV export") from None
    if table.num_rows == 0:
        raise ImportError_(f"{path}: no data rows after the header")
    return table


def _times(path: Path, table: pa.Table, fmt: str, lower: dict[str, str], opts: ImportOptions) -> np.ndarray:
    """Seconds per row, strictly increasing, or ImportError_ naming the line."""
    if fmt == "faceshift":
        t = table.column(lower["timestamp"]).to_numpy(zero_copy_only=False).astype(np.float64)
        bad = ~np.isfinite(t)
        if bad.any():
            raise ImportError_(f"{path}: line {int(np.argmax(bad)) + 2}, column {lower['timestamp']}: missing or non-finite time")
    else:
        parts = timecode_fields(table.column(lower["timecode"]).to_numpy(zero_copy_only=False), path)
        t = timecode_seconds(parts, timecode_rate(parts, opts.livelink_timecode_fps, path))
    step = np.diff(t)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0))
        what = "duplicate" if step[i] == 0 else "earlier than the line before (timestamps must increase)"
        raise ImportError_(f"{path}: line {i + 3}, column {lower.get('timestamp', lower.get('timecode'))}: {what} time {t[i + 1]:.6f}")
    return t


def _nan_rows(sub: np.ndarray, where, opts: ImportOptions) -> np.ndarray:
    """Rows with a missing value (dropped up to max_nan_fraction); ImportError_ for infinities or too many."""
    inf = np.isinf(sub)
    if inf.any():
        r, c = np.argwhere(inf)[0]
        raise ImportError_(f"{where(r, c)}: non-finite value {sub[r, c]}")
    nan_rows = np.isnan(sub).any(axis=1)
    if nan_rows.mean() > opts.max_nan_fraction:
        r = int(np.argmax(nan_rows))
        c = int(np.argmax(np.isnan(sub[r])))
        raise ImportError_(f"{where(r, c)}: missing value ({int(nan_rows.sum())} of {len(sub)} rows have one, over import.max_nan_fraction)")
    return nan_rows


def _check_range(sub: np.ndarray, full: float, where, opts: ImportOptions) -> int:
    """Clip `sub` (0-100) in place to 0-100: slightly outside is counted, further is an ImportError_."""
    tol = opts.clip_tolerance
    far = ((sub < -tol) | (sub > 100.0 + tol)) & ~np.isnan(sub)
    if far.any():
        r, c = np.argwhere(far)[0]
        raise ImportError_(f"{where(r, c)}: value {sub[r, c] * full / 100:g} is outside the 0-{full:g} scale")
    clipped = int((((sub < 0) | (sub > 100.0)) & ~np.isnan(sub)).sum())
    np.clip(sub, 0, 100, out=sub)
    return clipped


def _rig_columns(path: Path, table: pa.Table, fmt: str, lower: dict[str, str], n: int):
    """Frame numbers, tracking flags and head pose (None when not exported) of a CSV export."""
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
    return frame, tracking, head


def _fps(t: np.ndarray) -> float:
    step = np.diff(t)
    return round(float(1 / np.median(step)), 3) if len(step) else 0.0


def _table(rig: Rig, present: list[int], sub: np.ndarray, t: np.ndarray, frame: np.ndarray, tracking: np.ndarray,
           head: np.ndarray | None, tongue: np.ndarray | None, report: ImportReport,
           region: list[bool]) -> tuple[pa.Table, ImportReport]:
    """The imported table in rig order: `sub` holds the `present` channels' columns, on the 0-100 scale.

    Channels outside the take's face region are masked (and zeroed) even where the export has them.
    """
    n = len(t)
    values = np.zeros((n, rig.width), np.float32)
    values[:, present] = sub
    mask = np.zeros(rig.width, bool)
    mask[present] = True
    report.channels_present = [rig.channels[i] for i in sorted(present)]
    mask &= np.asarray(region, bool)
    values[:, ~mask] = 0
    out = pa.table(
        {
            "time": pa.array(t, pa.float64()),
            "frame": pa.array(frame.astype(np.int64)),
            "tracking": pa.array(np.asarray(tracking, bool)),
            "values": fixed_list(values, rig.width, pa.float32()),
            "mask": fixed_list(np.broadcast_to(mask, (n, rig.width)), rig.width, pa.bool_()),
            "head": fixed_list(head, 6, pa.float32()) if head is not None else pa.nulls(n, pa.list_(pa.float32(), 6)),
            "tongue": pa.array(tongue, pa.float32()) if tongue is not None else pa.nulls(n, pa.float32()),
        },
        schema=imported_schema(rig),
    )
    return out, report


def _read_matrix(path: Path, rig: Rig, opts: ImportOptions, fps: float | None, names_path: Path | None,
                 region: list[bool], length: AudioLength | None = None) -> tuple[pa.Table, ImportReport]:
    """A names list plus a frames x channels matrix (.npy pair, .npz, or CSV of names) at `fps`, from the audio's start."""
    if not fps or fps <= 0:
        raise ImportError_(f"{path}: a matrix export has no timestamps: give its frame rate (add-take --fps N)")
    frames_ok = None if length is None else lambda k: length.check(path, k / fps, f"its {k} frames at {fps:g} fps")
    if path.suffix.lower() in MATRIX_SUFFIXES:
        names, matrix = read_matrix(path, names_path, rig, opts.max_bytes, frames_ok)
    else:  # CSV with the rig's names as header
        _, names = sniff(path, opts, matrix_ok=True)
        _check_width(path, names, rig, set())
        if length is not None:
            length.check_rows(path, fps)
        table = _read_csv(path, names)
        matrix = np.stack([table.column(c).to_numpy(zero_copy_only=False) for c in names if c.strip()], axis=1)
        names = [c for c in names if c.strip()]
    cmap = map_columns(str(names_path or path), names, set(), rig)
    cols = list(cmap.channel_cols.items())
    pos = {name: j for j, name in enumerate(names)}
    sub = matrix[:, [pos[c] for _, c in cols]].astype(np.float64) * (100.0 / rig.scale)
    where = lambda r, c: f"{path}: frame {r}, channel {cols[c][1]}"  # noqa: E731
    nan_rows = _nan_rows(sub, where, opts)
    clipped = _check_range(sub, rig.scale, where, opts)
    n = len(sub)
    if frames_ok is not None:
        frames_ok(n)
    keep = ~nan_rows
    t = np.arange(n) / float(fps)
    report = ImportReport(source=path.name, format="matrix", rig=rig.name, rows_in=n, rows_out=int(keep.sum()),
                          nan_rows_dropped=int(nan_rows.sum()), values_clipped=clipped, fps_estimate=float(fps),
                          audio_seconds=length.seconds if length else 0.0)
    return _table(rig, [i for i, _ in cols], sub[keep], t[keep], np.arange(n)[keep], np.ones(int(keep.sum()), bool),
                  None, None, report, region)


def report_json(report: ImportReport) -> str:
    """The report as JSON text."""
    import json

    return json.dumps(asdict(report), indent=2) + "\n"


def read_take(take: Path, session, opts: ImportOptions | None = None,
              first_frame_at: float | None = None) -> tuple[pa.Table, ImportReport]:
    """A take folder's export exactly as import reads it (`a2f attach-solver` checks with this too): session.json's
    export, rig, frame rate and face region, with the take's names file when it has one; no clock shift. The audio
    is placed by its first sample against the export's times shifted onto the capture clock, or against
    `first_frame_at`, the capture time of the export's first frame, where the shift is not yet known."""
    from capture.rigs import for_take

    names = take / NAMES_FILE
    audio = take / session.audio.file  # its length bounds the export (align fails a take without audio)
    first, start, offset = float(session.audio.first_sample_time), None, 0.0
    if first_frame_at is not None:
        offset = first - first_frame_at
    elif not session.audio.locked:
        start = first - float(session.solver_time_shift_s or 0)
    return read_export(take / session.solver, opts, for_take(take, session.rig), fps=session.fps,
                       names_path=names if names.is_file() else None, face_region=session.face_region,
                       audio=audio if audio.is_file() else None, audio_start=start, audio_offset_s=offset)


def run(params: dict, ctx) -> None:
    """Pipeline stage: import the take's solver export into `imported/<item>/`."""
    import pyarrow.parquet as pq

    from capture.session import Session

    take = ctx.deps[0]
    session = Session.read(take)
    opts = options(params)
    table, report = read_take(take, session, opts)
    if session.solver_time_shift_s:  # an export attached to a captured take, on its own clock
        i = table.schema.get_field_index("time")
        table = table.set_column(i, table.schema.field(i), pa.array(table.column(i).to_numpy() + session.solver_time_shift_s))
    out = ctx.outs[0]
    pq.write_table(table, out / "blendshapes.parquet", compression="zstd")
    (out / "import_report.json").write_text(report_json(report), encoding="utf-8")
    ctx.log.info("imported %s: %d rows (%d dropped), %d clipped", take, report.rows_out, report.nan_rows_dropped,
                 report.values_clipped)

