"""`a2f add-take`: an external export (Live Link Face, Faceshift, another solver) with its audio as a session folder."""

from __future__ import annotations

import argparse
import os
import re
import shutil
from pathlib import Path

from capture.session import AudioInfo, Counts, Session

from .audio import AudioError
from .importer import read_export
from .names import ImportError_

_SAFE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def add_take(workspace: Path, solver: Path, audio: Path, subset: str, take: str | None = None,
             actor: str = "external", audio_offset_s: float = 0.0) -> Path:
    """Check the export and audio, then write `raw/<subset>/<take>/`; nothing is written for a rejected export."""
    import soundfile as sf

    for name, value in (("--subset", subset), ("--take", take or "x")):
        if not _SAFE.match(value) or ".." in value:
            raise ValueError(f"{name} {value!r}: use letters, digits, '_', '-' and '.' (no path separators)")
    take = take or re.sub(r"[^A-Za-z0-9_.-]+", "_", solver.stem).strip("_.") or "take"
    table, report = read_export(solver)
    try:
        info = sf.info(str(audio))
    except (RuntimeError, sf.LibsndfileError) as exc:
        raise AudioError(f"{audio}: not a readable audio file ({exc})") from None
    if info.frames == 0:
        raise AudioError(f"{audio}: no audio samples")
    final = workspace / "raw" / subset / take
    if final.exists():
        raise ValueError(f"{final}: a take of that name exists (choose another --take)")
    times = table.column("time").to_numpy()
    present = set(report.channels_present)
    from capture import channels as C

    upper = any(n in present for n in C.region_names("upper"))
    region = "lower" if subset.startswith("F") else "full" if subset.startswith("M") else ("full" if upper else "lower")
    tmp = final.with_name(f".{take}.a2f-add")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        shutil.copyfile(solver, tmp / "solver.csv")
        audio_name = "audio" + (audio.suffix.lower() or ".wav")
        shutil.copyfile(audio, tmp / audio_name)
        session = Session(
            take_id=take, subset=subset, actor_id=actor, script="", face_region=region,
            fps=float(report.fps_estimate) or 30.0, camera={"model": f"external:{report.format}", "serial": "",
                                                             "source_file": str(solver)},
            audio=AudioInfo(audio_name, int(info.samplerate), int(info.channels), float(times[0]) + audio_offset_s, 0),
            capture_start=float(times[0]), capture_end=float(times[-1]),
            counts=Counts(frames=int(table.num_rows), dropped_frames=0, audio_xruns=0), source="add-take",
        )
        session.write(tmp)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def cmd_add_take(args: argparse.Namespace) -> int:
    """CLI entry of `a2f add-take`."""
    from dag.errors import UserError

    root = Path(args.C).resolve()
    if not (root / "pipelines.yaml").is_file():
        raise UserError(f"{root}: no pipelines.yaml here (use -C WORKSPACE, or 'a2f init DIR --no-simulator')", code=2)
    for flag, path in (("--solver", args.solver), ("--audio", args.audio)):
        if not Path(path).is_file():
            raise UserError(f"{flag} {path}: no such file", code=2)
    try:
        folder = add_take(root, Path(args.solver), Path(args.audio), args.subset, args.take, args.actor, args.audio_offset)
    except (ImportError_, AudioError, ValueError) as exc:
        raise UserError(str(exc), code=2) from None
    print(f"added {folder.relative_to(root)}; `a2f -C {args.C} run` processes it")
    return 0
