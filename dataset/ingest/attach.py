"""`a2f attach-solver TAKE FILE`: a face solver's export of a captured take (live or replayed) joins that take,
with the mapping from the export's clock to the capture clock recorded in session.json."""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

import numpy as np

from capture.rigs import BUILTIN, RIG_FILE, Rig, RigError, for_take, read_names, write_rig
from capture.session import Session, SessionError
from dag import durable, faults
from dag.mutex import RecordsLock

from dataset import catalog as K
from dataset.ingest import takerig as R
from dataset.ingest.addtake import take_fps
from dataset.ingest.importer import NAMES_FILE, ImportOptions, ImportReport, copy_bounded, read_take, workspace_options
from dataset.ingest.matrix import MATRIX_SUFFIXES
from dataset.ingest.names import ImportError_

CLOCKS = ("video", "capture")


def time_shift(clock: str, first_export_time: float, capture_start: float, offset_s: float) -> float:
    """Seconds to add to the export's times: 'video' puts its first frame on the take's first video frame,
    'capture' means the export already counts capture-clock seconds; `offset_s` is added either way."""
    if clock not in CLOCKS:
        raise ValueError(f"--clock {clock!r}: one of {', '.join(CLOCKS)}")
    return (capture_start - first_export_time if clock == "video" else 0.0) + offset_s


def attach_solver(root: Path, take: Path, export: Path, clock: str = "video", offset_s: float = 0.0,
                  fps: float | None = None, channel_names: Path | None = None, rig_name: str | None = None,
                  replace: bool = False) -> Session:
    """Check `export` against the take's subset and rig, then swap in, in one step, the take folder with it (and its
    names file and rig.json, or none) under the workspace's records lock; the export is copied once into the new
    folder (within import.max_bytes) and the copy, as import will read it with the workspace's options, is what is
    checked and kept, with its frame rate as add-take takes it (take_fps)."""
    with RecordsLock(root, f"a2f attach-solver {take.parent.name}/{take.name}"):
        session = Session.read(take)
        if session.state == "recording":
            raise SessionError(f"{take}/session.json: field state: 'recording': finish it first (a2f capture --recover {take})")
        old = session.solver
        if old and (take / old).exists() and not replace:
            raise ValueError(f"{take}: already has a solver export ({old}); --replace swaps it")
        cat = K.load(root)
        rig = _rig(cat, take, session, channel_names, rig_name)
        R.check_subset(cat, session.subset, rig)
        session.rig, session.fps = rig.name, float(fps or session.fps)  # what a matrix export is read at
        opts = workspace_options(root)
        time_shift(clock, 0.0, 0.0, 0.0)  # the clock checked before anything is copied
        undo = None
        try:
            with durable.swapping(take) as tmp:
                session.solver = _copy_export(export, tmp, opts)
                _fill(take, tmp, old, channel_names, rig)
                table, report = _as_import_reads(tmp, take, export, session, opts, (clock, offset_s))
                session.fps = _fps(fps, report, export, session)  # refused here, before the swap
                R.check_channels(export, session.subset, rig, session.face_region, report.channels_present)
                times = table.column("time").to_numpy()
                session.solver_time_shift_s = round(time_shift(clock, float(times[0]), float(session.capture_start), offset_s), 6)
                session.write(tmp)
                if R.needs_register(cat, session.subset, rig):
                    undo = K.register(cat, session.subset, K.SubsetDecl(session.actor_id, rig.name, session.face_region), rig)
                faults.point("attach")  # everything written aside, the take not yet swapped (bench/concurrency, tests)
        except BaseException:
            if undo is not None:
                undo()
            raise
    return session


def _fps(given: float | None, report: ImportReport, export: Path, session: Session) -> float:
    """The frame rate session.json records: with --fps, add-take's (take_fps: a timestamped export's estimate,
    refusing an --fps more than FPS_TOLERANCE from it; a matrix export's --fps); without, the session's own (a
    captured take's camera rate, which its preview reads)."""
    if given:
        return take_fps(given, report, export)
    return float(session.fps)


def _rig(cat: K.Catalog, take: Path, session: Session, channel_names: Path | None, rig_name: str | None) -> Rig:
    """The export's rig: --rig, the subset's or the take's, checked against --channel-names (one check with add-take)."""
    declared = cat.subsets.get(session.subset)
    name = rig_name or (declared.rig if declared else session.rig)
    own = for_take(take, session.rig) if (take / RIG_FILE).is_file() else None
    rig = R.resolve(cat, name, channel_names, extra={own.name: own} if own else None)
    if rig is None:
        raise RigError(f"{take}/session.json: field rig: empty; name the export's rig (--rig NAME)")
    return rig


def _copy_export(export: Path, tmp: Path, opts: ImportOptions) -> str:
    """`export` copied once into the new take folder, within import.max_bytes, named by its content's hash."""
    suffix = export.suffix.lower() if export.suffix.lower() in MATRIX_SUFFIXES else ".csv"
    part = tmp / f".incoming{suffix}"
    name = f"solver-{copy_bounded(export, part, opts.max_bytes)[:12]}{suffix}"
    part.rename(tmp / name)
    return name


def _as_import_reads(tmp: Path, take: Path, export: Path, session: Session, opts: ImportOptions,
                     placed: tuple[str, float]):
    """The new folder's export read exactly as `a2f run import` will read it once its shift is recorded (the audio
    placed by --clock and --offset, `placed`); errors name the user's export and the take's own path."""
    clock, offset_s = placed
    at = float(session.capture_start) + offset_s if clock == "video" else None
    if clock == "capture":
        session.solver_time_shift_s = offset_s  # time_shift's, known before the export is read
    try:
        return read_take(tmp, session, opts, first_frame_at=at)
    except (ImportError_, RigError) as exc:
        raise type(exc)(str(exc).replace(str(tmp / session.solver), str(export)).replace(str(tmp), str(take))) from None


def _fill(take: Path, tmp: Path, old: str, channel_names: Path | None, rig: Rig) -> None:
    """The new take folder beside its export: the take's files (hard links; not its old export, names file or
    rig.json), the export's names file when given, and rig.json for a rig that is not built in."""
    skip = {"session.json", old, NAMES_FILE, RIG_FILE}
    for entry in take.iterdir():
        if entry.name in skip or (tmp / entry.name).exists():
            continue
        if entry.is_symlink() or not entry.is_file():
            if entry.is_dir() and not entry.is_symlink():
                shutil.copytree(entry, tmp / entry.name, symlinks=True, copy_function=_link)
            else:
                shutil.copy2(entry, tmp / entry.name, follow_symlinks=False)
            continue
        _link(entry, tmp / entry.name)
    if channel_names is not None:
        with open(tmp / NAMES_FILE, "wb") as fh:
            np.save(fh, np.array(read_names(channel_names)))
    if rig.name not in BUILTIN:
        write_rig(tmp, rig)


def _link(src: Path | str, dst: Path | str) -> None:
    """A hard link where the file system allows one, else a copy (a take's files are replaced, never edited)."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def cmd_attach_solver(args: argparse.Namespace) -> int:
    """CLI entry of `a2f attach-solver`."""
    from dag.errors import UserError

    root = Path(args.C).resolve()
    take, export = Path(args.take), Path(args.file)
    if not (take / "session.json").is_file():
        raise UserError(f"{take}: not a take folder (no session.json)", code=2)
    if take.is_symlink() or take.resolve().parent.parent != root / "raw":
        raise UserError(f"{take}: not a take folder raw/SUBSET/TAKE of the workspace {root} (-C)", code=2)
    for flag, path in (("FILE", export), ("--channel-names", args.channel_names)):
        if path is not None and not Path(path).is_file():
            raise UserError(f"{flag} {path}: no such file", code=2)
    try:
        session = attach_solver(root, take.resolve(), export, args.clock, args.offset, args.fps,
                                Path(args.channel_names) if args.channel_names else None, args.rig, args.replace)
    except (ImportError_, RigError, SessionError, ValueError) as exc:
        raise UserError(str(exc), code=2) from None
    print(f"attached {export.name} to {take} as {session.solver} (rig {session.rig}; export times "
          f"{session.solver_time_shift_s:+.6f} s onto the capture clock)")
    return 0
