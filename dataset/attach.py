"""`a2f attach-solver TAKE FILE`: a face solver's export of a captured take (live or replayed) joins that take,
with the mapping from the export's clock to the capture clock recorded in session.json."""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

import numpy as np

from capture.rigs import BUILTIN, RigError, for_take, make, read_names, write_rig
from capture.session import Session, SessionError
from dag import durable

from .importer import NAMES_FILE, read_export
from .matrix import MATRIX_SUFFIXES
from .names import ImportError_

CLOCKS = ("video", "capture")


def time_shift(clock: str, first_export_time: float, capture_start: float, offset_s: float) -> float:
    """Seconds to add to the export's times: 'video' puts its first frame on the take's first video frame,
    'capture' means the export already counts capture-clock seconds; `offset_s` is added either way."""
    if clock not in CLOCKS:
        raise ValueError(f"--clock {clock!r}: one of {', '.join(CLOCKS)}")
    return (capture_start - first_export_time if clock == "video" else 0.0) + offset_s


def attach_solver(take: Path, export: Path, clock: str = "video", offset_s: float = 0.0, fps: float | None = None,
                  channel_names: Path | None = None, rig_name: str | None = None, replace: bool = False) -> Session:
    """Check `export` against the take's rig, copy it into the take and point session.json at it (written last)."""
    session = Session.read(take)
    if session.state == "recording":
        raise SessionError(f"{take}/session.json: field state: 'recording': finish it first (a2f capture --recover {take})")
    old = take / session.solver
    if old.exists() and not replace:
        raise ValueError(f"{take}: already has a solver export ({session.solver}); --replace swaps it")
    rig = for_take(take, rig_name or session.rig) if channel_names is None else \
        make(rig_name or f"{session.subset}-rig", read_names(channel_names), where=f"--channel-names {channel_names}")
    table, report = read_export(export, rig=rig, fps=fps or session.fps, names_path=channel_names,
                                face_region=session.face_region)
    times = table.column("time").to_numpy()
    shift = time_shift(clock, float(times[0]), float(session.capture_start), offset_s)
    suffix = export.suffix.lower() if export.suffix.lower() in MATRIX_SUFFIXES else ".csv"
    data = export.read_bytes()
    name = f"solver-{hashlib.sha256(data).hexdigest()[:12]}{suffix}"  # a new name: session.json is the switch
    try:
        durable.write_bytes(take / name, data)
        if channel_names is not None:
            with durable.replacing(take / NAMES_FILE) as tmp, open(tmp, "wb") as fh:
                np.save(fh, np.array(read_names(channel_names)))
        if rig.name not in BUILTIN:
            write_rig(take, rig)
        session.solver, session.rig, session.solver_time_shift_s = name, rig.name, round(shift, 6)
        session.write(take)  # the commit point: before it, the take still names its old (or no) export
    except BaseException:
        if name != old.name:
            (take / name).unlink(missing_ok=True)
        raise
    if old.exists() and old.name != name:
        old.unlink()
    return session


def cmd_attach_solver(args: argparse.Namespace) -> int:
    """CLI entry of `a2f attach-solver`."""
    from dag.errors import UserError

    take, export = Path(args.take), Path(args.file)
    if not (take / "session.json").is_file():
        raise UserError(f"{take}: not a take folder (no session.json)", code=2)
    for flag, path in (("FILE", export), ("--channel-names", args.channel_names)):
        if path is not None and not Path(path).is_file():
            raise UserError(f"{flag} {path}: no such file", code=2)
    try:
        session = attach_solver(take, export, args.clock, args.offset, args.fps,
                                Path(args.channel_names) if args.channel_names else None, args.rig, args.replace)
    except (ImportError_, RigError, SessionError, ValueError) as exc:
        raise UserError(str(exc), code=2) from None
    print(f"attached {export.name} to {take} as {session.solver} (rig {session.rig}; export times "
          f"{session.solver_time_shift_s:+.6f} s onto the capture clock)")
    return 0

