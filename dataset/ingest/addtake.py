"""Adding an external export (Live Link Face, Faceshift, a names + matrix pair, another solver) with its audio as a
session folder; the `a2f add-take` command is in addtake_cmd.py."""

from __future__ import annotations

import contextlib
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dag import durable
from dag.mutex import RecordsLock

from capture import wav
from capture.rigs import BUILTIN, Rig, RigError, read_names, write_rig
from capture.session import SPLITS, AudioInfo, Counts, Session, check_label

from dataset import catalog as K
from dataset.ingest import takerig as R
from dataset.audio import AudioError
from dataset.ingest.importer import NAMES_FILE, ImportOptions, ImportReport, copy_bounded, read_export, sniff, workspace_options
from dataset.ingest.matrix import MATRIX_SUFFIXES
from dataset.ingest.names import ImportError_

_SAFE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass
class TakeSpec:
    """What the user said about an external take (the add-take flags)."""

    solver: Path
    audio: Path
    subset: str
    take: str | None = None
    actor: str | None = None
    rig: str | None = None
    channel_names: Path | None = None
    mouth: tuple[str, ...] = ()
    face_region: str | None = None
    fps: float | None = None
    split: str | None = None
    audio_offset_s: float = 0.0
    placement: str = ""  # how audio_offset_s was found (session.json audio.placement; empty: given or 0)
    camera: dict[str, str] = field(default_factory=dict)  # more about the device, kept in session.json `camera`
    records: dict[str, str] = field(default_factory=dict)  # file name -> text, written into the take folder


def _check_names(spec: TakeSpec) -> None:
    for flag, value in (("--subset", spec.subset), ("--take", spec.take), ("--actor", spec.actor), ("--rig", spec.rig)):
        if value is not None:  # given, even empty: it must be a usable name
            check_label(flag, value)
    if spec.split is not None and spec.split not in SPLITS:
        raise ValueError(f"--split {spec.split!r}: one of {', '.join(SPLITS)}")
    if spec.face_region is not None and spec.face_region not in K.REGIONS:
        raise ValueError(f"--face-region {spec.face_region!r}: one of {', '.join(K.REGIONS)}")


def _choose_rig(spec: TakeSpec, cat: K.Catalog, opts: ImportOptions) -> Rig:
    """The take's rig: --channel-names (a new rig, or checked against a known one), --rig, the subset's, or the export's kind."""
    declared = cat.subsets.get(spec.subset)
    rig = R.resolve(cat, spec.rig or (declared.rig if declared else None), spec.channel_names, spec.mouth)
    if rig is not None:
        return rig
    if spec.solver.suffix.lower() in MATRIX_SUFFIXES:
        raise RigError(f"{spec.solver}: a matrix export needs its rig (--rig NAME, --channel-names FILE)")
    fmt, _ = sniff(spec.solver, opts, matrix_ok=True)
    if fmt == "matrix":
        raise RigError(f"{spec.solver}: no time column: a matrix export needs --rig or --channel-names, and --fps")
    return cat.rig("arkit52" if fmt == "livelink" else "faceshift51")


def _region(spec: TakeSpec, rig: Rig, report: ImportReport, declared: K.SubsetDecl | None) -> str:
    """The face region: declared for the subset, given, or the smallest region that holds every exported channel."""
    if declared is not None:
        if spec.face_region and spec.face_region != declared.face_region:
            raise RigError(f"--face-region {spec.face_region}: subset {spec.subset} records '{declared.face_region}'")
        return declared.face_region
    if spec.face_region:
        return spec.face_region
    present = set(report.channels_present)
    for region in ("lower", "upper"):
        inside = {c for c, r in zip(rig.channels, rig.regions) if r == region}
        if present == inside:
            return region
    return "full"


def _check_audio(audio: Path, limit: int) -> wav.Header:
    """The audio's header, checked before it is copied: readable, within import.max_bytes, and no larger than its
    header's samples could fill; AudioError naming the file otherwise."""
    head = wav.header(audio)
    size = audio.stat().st_size
    if size > limit:
        raise AudioError(f"{audio}: {size / 1e9:.1f} GB is more than import.max_bytes ({limit / 1e9:.1f} GB)")
    if size > head.frames * head.channels * 8 + (1 << 20):  # 64-bit samples and a megabyte of metadata at most
        raise AudioError(f"{audio}: {size} bytes, more than its header's {head.frames} samples of {head.channels} "
                         f"channel(s) could hold")
    return head


@dataclass
class _Checked:
    """An export and its audio checked against the catalog as it is."""

    rig: Rig
    decl: K.SubsetDecl
    registers: bool
    table: object
    report: ImportReport
    info: wav.Header
    fps: float


FPS_TOLERANCE = 0.02  # --fps may differ this much (a fraction) from a timestamped export's own rate


def take_fps(given: float | None, report: ImportReport, export: Path) -> float:
    """The take's frame rate: a matrix export's --fps, a timestamped export's estimate from its times (ImportError_
    naming both when --fps disagrees with it by more than FPS_TOLERANCE)."""
    estimate = report.fps_estimate
    if report.format == "matrix" or not estimate:
        return float(given or estimate or 30.0)
    if given and abs(given - estimate) > FPS_TOLERANCE * estimate:
        raise ImportError_(f"{export}: --fps {given:g}, but its timestamps give {estimate:g} fps (more than "
                           f"{FPS_TOLERANCE:.0%} apart): leave --fps out for a timestamped export")
    return float(estimate)


def _check(spec: TakeSpec, cat: K.Catalog, opts: ImportOptions) -> _Checked:
    """Check the export, its rig and the audio (placed by --audio-offset) against `cat` with the workspace's `opts`."""
    rig = _choose_rig(spec, cat, opts)
    declared = R.check_subset(cat, spec.subset, rig, spec.actor)
    table, report = read_export(spec.solver, opts, rig=rig, fps=spec.fps, names_path=spec.channel_names,
                                audio=spec.audio, audio_offset_s=spec.audio_offset_s)
    info = _check_audio(spec.audio, opts.max_bytes)
    region = _region(spec, rig, report, declared)
    R.check_channels(spec.solver, spec.subset, rig, region, report.channels_present)
    decl = K.SubsetDecl(declared.actor if declared else (spec.actor or spec.subset), rig.name, region)
    fps = take_fps(spec.fps, report, spec.solver)
    return _Checked(rig, decl, R.needs_register(cat, spec.subset, rig), table, report, info, fps)


def add_take(workspace: Path, spec: TakeSpec) -> Path:
    """Check the export, its rig and the audio, then write `raw/<subset>/<take>/` and the catalog together under the
    workspace's records lock; nothing is written for a rejected take, and no take replaces another."""
    _check_names(spec)
    take = spec.take or re.sub(r"[^A-Za-z0-9_.-]+", "_", spec.solver.stem).strip("_.") or "take"
    if not _SAFE.match(take):
        raise ValueError(f"--take {take!r}: use letters, digits, '_', '-' and '.'")
    final = workspace / "raw" / spec.subset / take
    if final.exists():
        raise ValueError(f"{final}: a take of that name exists (choose another --take)")
    opts = workspace_options(workspace)
    if spec.solver.stat().st_size > opts.max_bytes:  # bounded before it is copied
        raise ImportError_(f"{spec.solver}: more than import.max_bytes ({opts.max_bytes / 1e9:.1f} GB)")
    _check_audio(spec.audio, opts.max_bytes)
    with RecordsLock(workspace, f"a2f add-take {spec.subset}/{take}"):
        _place(final, spec, workspace, opts)
    return final


def _place(final: Path, spec: TakeSpec, workspace: Path, opts: ImportOptions) -> None:
    """The take folder built aside from copies of the user's files (what is checked is what is kept), the catalog
    written, then the folder placed in one rename, never over another take; a failure at any step leaves the
    catalog and raw/ as they were."""
    undo, new_subset = None, not final.parent.exists()
    try:
        with durable.placing_once(final, theirs_ok=False) as tmp:
            kept = _copy_in(spec, tmp, opts.max_bytes)
            cat = K.load(workspace)  # as it is now, under the lock
            try:
                checked = _check(kept, cat, opts)
            except (ImportError_, AudioError, RigError) as exc:
                raise _as_given(exc, spec, kept, final) from None
            _write_take(tmp, final.name, spec, kept, checked)
            if checked.registers:  # first: a crash before the rename leaves a declaration, never an unknown take
                undo = K.register(cat, spec.subset, checked.decl, checked.rig)
    except BaseException as exc:
        if undo is not None:
            undo()
        if new_subset:
            with contextlib.suppress(OSError):
                final.parent.rmdir()  # only when still empty
        if isinstance(exc, FileExistsError):
            raise ValueError(f"{final}: a take of that name exists (choose another --take)") from None
        raise


def _copy_in(spec: TakeSpec, tmp: Path, limit: int) -> TakeSpec:
    """The export, the audio (each at most `limit` bytes) and the channel names copied into the new take folder;
    the spec naming the copies."""
    suffix = spec.solver.suffix.lower() if spec.solver.suffix.lower() in MATRIX_SUFFIXES else ".csv"
    solver, audio = tmp / f"solver{suffix}", tmp / ("audio" + (spec.audio.suffix.lower() or ".wav"))
    copy_bounded(spec.solver, solver, limit)
    copy_bounded(spec.audio, audio, limit)
    names = None
    if spec.channel_names is not None:
        names = tmp / NAMES_FILE
        np.save(names, np.array(read_names(spec.channel_names)))
    return replace(spec, solver=solver, audio=audio, channel_names=names)


def _as_given(exc: Exception, spec: TakeSpec, kept: TakeSpec, final: Path) -> Exception:
    """`exc` with the copies' paths named as the user gave them."""
    text = str(exc)
    for copy, given in ((kept.solver, spec.solver), (kept.audio, spec.audio), (kept.channel_names, spec.channel_names)):
        if copy is not None:
            text = text.replace(str(copy), str(given))
    return type(exc)(text.replace(str(kept.solver.parent), str(final)))


def _write_take(tmp: Path, take_id: str, spec: TakeSpec, kept: TakeSpec, checked: _Checked) -> None:
    """The rest of the take folder beside the copies: the names of a matrix export, rig.json, session.json."""
    rig, decl, table, report, info = checked.rig, checked.decl, checked.table, checked.report, checked.info
    times = table.column("time").to_numpy()
    if kept.channel_names is None and kept.solver.suffix in MATRIX_SUFFIXES:
        np.save(tmp / NAMES_FILE, np.array(rig.channels))
    if rig.name not in BUILTIN:
        write_rig(tmp, rig)
    for name, text in spec.records.items():
        durable.write_text(tmp / name, text)
    session = Session(
        take_id=take_id, subset=spec.subset, actor_id=decl.actor, script="", face_region=decl.face_region,
        rig=rig.name, split=spec.split, fps=checked.fps, solver=kept.solver.name,
        camera={"model": f"external:{report.format}", "serial": "", "source_file": spec.solver.name, **spec.camera},
        audio=AudioInfo(kept.audio.name, int(info.rate), int(info.channels), float(times[0]) + spec.audio_offset_s, 0,
                        locked=report.format == "matrix", placement=spec.placement),
        capture_start=float(times[0]), capture_end=float(times[-1]),
        counts=Counts(frames=int(table.num_rows), dropped_frames=0, audio_xruns=0), source="add-take",
    )
    session.write(tmp)
