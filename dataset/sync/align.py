"""The `align` stage: a rig's curves on an exact 30 FPS grid and audio at 44.1 kHz placed frame by frame."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from capture.session import RIG_SOURCES, Session

from dataset.rates import FPS, SAMPLE_RATE
from dataset.sync import timing as sync
from dataset.sync.levels import audio_levels
from dataset.audio import read_mono, write_pcm16
from dataset.schema import IMPORTED, aligned_schema, check, fixed_list, matrix, rig_of

AUDIO_CLOCK = "audio_clock.csv"
MIN_CLOCK_BLOCK = 32  # samples per audio callback block, at least: bounds the stamps read from audio_clock.csv


@dataclass
class AlignReport:
    """What alignment found and did, per take."""

    frames: int
    valid_frames: int
    masked_frames: int
    interpolated_frames: int
    dropped_camera_frames: int
    grid_start: float
    audio_first_sample_reported: float
    audio_first_sample: float  # after correction
    offset_s: float  # audio first sample minus first grid frame, after correction
    residual_s: float  # what the mouth/energy check found beyond the reported stamp
    corrected: bool
    confidence_r: float
    confidence_z: float
    audio_rate_nominal: int
    audio_rate_fitted: float
    audio_drift_ppm: float
    video_drift_ppm: float
    clock_source: str
    mouth_channels: list[str]  # the rig's mouth-opening channels the offset check used (none: not checked)
    audio_level_dbfs: float  # the placed audio's frame RMS at levels.LOUD_PERCENTILE: what the QA gate min_audio_dbfs reads
    audio_peak_dbfs: float  # its largest sample
    audio_active_fraction: float  # its frames within levels.ACTIVE_RANGE_DB of the loudest, above levels.ACTIVE_FLOOR_DBFS
    session_source: str = ""  # session.json `source`: capture | replay | simulate | add-take | livelink
    audio_clock: bool = False  # an audio clock (audio_clock.csv) was recorded and fitted: drift measured
    placement: str = ""  # how session.json's first-sample time was found, when it says (Live Link timecodes)


@dataclass
class AlignOptions:
    """params.yaml `align:`."""

    max_gap_frames: int = 3
    mouth_lead_s: float = 0.012  # mouth-opening rate leads speech-energy onsets by this much; measured, see docs/concepts/alignment.md
    max_offset_s: float = 0.5
    correct: bool = True
    min_r: float = 0.2
    min_z: float = 4.0


def align_take(raw: Path, imported: Path, opts: AlignOptions) -> tuple[pa.Table, np.ndarray, AlignReport]:
    """The aligned frame table, 44.1 kHz audio (float32, len = frames x 1470) and the report."""
    session = Session.read(raw)
    path = imported / "blendshapes.parquet"
    table = pq.ParquetFile(path).read()  # one file: read_table would import pyarrow.dataset (0.45 s per worker)
    check(table, IMPORTED, str(path))
    rig = rig_of(table, str(path))
    t = table.column("time").to_numpy()
    values = matrix(table.column("values"), rig.width, np.float32)
    mask = matrix(table.column("mask"), rig.width, bool)
    tracking = table.column("tracking").to_numpy(zero_copy_only=False)
    frames = table.column("frame").to_numpy()
    period = sync.fit_frame_period(frames, t)
    grid_t = sync.grid(t[0], t[-1])
    g = sync.to_grid(t, values, tracking, grid_t, opts.max_gap_frames)
    recorded = mask.any(axis=0)

    audio, rate = read_mono(raw / session.audio.file, max_seconds=_audio_bound(imported, len(grid_t) / FPS))
    a0_reported = float(session.audio.first_sample_time)
    clock_file = raw / AUDIO_CLOCK
    if clock_file.is_file():
        stamps = _read_clock(clock_file, len(audio))
        a0, rate_true = sync.fit_clock(stamps[:, 0], stamps[:, 1])
        source = AUDIO_CLOCK
    else:
        a0, rate_true = a0_reported, float(rate)
        source = "export (frames counted from the audio's first sample)" if session.audio.locked else "session.json"
    placed = sync.place_audio(audio, rate_true, a0, grid_t[0], len(grid_t))

    mouth_idx = [i for i in rig.mouth_indices() if recorded[i]]
    est = sync.OffsetEstimate(0.0, 0.0, 0.0, False)
    if mouth_idx:
        mouth = g.values[:, mouth_idx].sum(axis=1)
        est = sync.estimate_offset(placed, mouth, g.valid, opts.mouth_lead_s, opts.max_offset_s,
                                   min_r=opts.min_r, min_z=opts.min_z)
    corrected = bool(est.confident and opts.correct and not session.audio.locked)
    if corrected:
        placed = sync.shift_samples(placed, -est.residual_s, len(placed))
        a0 -= est.residual_s

    k = len(grid_t)
    out = pa.table(
        {
            "frame": pa.array(np.arange(k, dtype=np.int64)),
            "time": pa.array(grid_t),
            "values": fixed_list(g.values, rig.width, pa.float32()),
            "mask": fixed_list(np.broadcast_to(recorded, (k, rig.width)), rig.width, pa.bool_()),
            "valid": pa.array(g.valid),
            "interpolated": pa.array(g.interpolated),
        },
        schema=aligned_schema(rig),
    )
    seq_gaps = np.diff(frames)
    report = AlignReport(
        frames=k, valid_frames=int(g.valid.sum()), masked_frames=int((~g.valid).sum()),
        interpolated_frames=int(g.interpolated.sum()),
        dropped_camera_frames=int(session.counts.dropped_frames) if session.source != "add-take" else int((seq_gaps[seq_gaps > 1] - 1).sum()),
        grid_start=float(grid_t[0]), audio_first_sample_reported=a0_reported, audio_first_sample=float(a0),
        offset_s=float(a0 - grid_t[0]), residual_s=est.residual_s, corrected=corrected,
        confidence_r=round(est.peak_r, 4), confidence_z=round(est.z_score, 2), audio_rate_nominal=int(rate),
        audio_rate_fitted=float(rate_true), audio_drift_ppm=round((rate_true / rate - 1) * 1e6, 2),
        video_drift_ppm=round((1 / (period * FPS) - 1) * 1e6, 2) if session.source in RIG_SOURCES else 0.0,
        clock_source=source, mouth_channels=[rig.channels[i] for i in mouth_idx],
        session_source=session.source, audio_clock=source == AUDIO_CLOCK,
        placement=session.audio.placement if source != AUDIO_CLOCK else "",
        **audio_levels(placed),
    )
    return out, placed, report


def _read_clock(path: Path, samples: int) -> np.ndarray:
    """(sample index, capture time) stamps, at most one per MIN_CLOCK_BLOCK samples of the audio (lines counted
    before parsing); AudioError naming the file otherwise."""
    from dataset.audio import AudioError
    from dataset.ingest.duration import count_lines

    limit = samples // MIN_CLOCK_BLOCK + 16
    if count_lines(path, limit) > limit:
        raise AudioError(f"{path}: over {limit} lines, more than one stamp per {MIN_CLOCK_BLOCK} samples of its "
                         f"{samples}-sample audio")
    try:
        stamps = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise AudioError(f"{path}: not a table of sample index, time ({str(exc).splitlines()[0][:80]})") from None
    if stamps.shape[1] != 2 or len(stamps) < 2:
        raise AudioError(f"{path}: expected sample index, time rows, got shape {stamps.shape}")
    return stamps


def _audio_bound(imported: Path, take_s: float) -> float:
    """The longest audio this take may decode: the length import checked against its export (import_report.json),
    or, for a table imported without that check, the take's length within the workspace's import tolerance
    (params.yaml `import:`; `imported` is imported/SUBSET/TAKE of the workspace)."""
    from dataset.ingest.duration import longest_partner
    from dataset.ingest.importer import workspace_options

    from capture.records import read_json

    try:
        checked = float(read_json(imported / "import_report.json").get("audio_seconds") or 0)
    except (OSError, ValueError, AttributeError, TypeError):
        checked = 0.0
    if checked > 0:
        return checked
    opts = workspace_options(imported.resolve().parents[2])
    return longest_partner(take_s, opts.max_duration_gap_s, opts.max_duration_gap)


def run(params: dict, ctx) -> None:
    """Pipeline stage: align one take (deps: its raw session folder and its imported table)."""
    opts = AlignOptions(**(params.get("align") or {}))
    raw, imported = ctx.deps[0], ctx.deps[1]
    table, audio, report = align_take(raw, imported, opts)
    out = ctx.outs[0]
    pq.write_table(table, out / "frames.parquet", compression="zstd")
    write_pcm16(out / "audio.wav", audio, SAMPLE_RATE)
    (out / "align_report.json").write_text(json.dumps(asdict(report), indent=2) + "\n", encoding="utf-8")
    ctx.log.info("aligned %s: %d frames (%d masked), residual %.1f ms (%s), drift %.1f ppm", raw, report.frames,
                 report.masked_frames, report.residual_s * 1000, "corrected" if report.corrected else "kept",
                 report.audio_drift_ppm)
