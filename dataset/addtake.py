"""`a2f add-take`: an external export (Live Link Face, Faceshift, a names + matrix pair, another solver) with its audio as a session folder."""

from __future__ import annotations

import argparse
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dag import durable

from capture.rigs import BUILTIN, Rig, RigError, make, read_names, write_rig
from capture.session import SPLITS, AudioInfo, Counts, Session, check_label

from . import catalog as K
from .audio import AudioError
from .importer import NAMES_FILE, ImportOptions, ImportReport, read_export, sniff
from .matrix import MATRIX_SUFFIXES
from .names import ImportError_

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


def _check_names(spec: TakeSpec) -> None:
    for flag, value in (("--subset", spec.subset), ("--take", spec.take), ("--actor", spec.actor), ("--rig", spec.rig)):
        if value is not None:  # given, even empty: it must be a usable name
            check_label(flag, value)
    if spec.split is not None and spec.split not in SPLITS:
        raise ValueError(f"--split {spec.split!r}: one of {', '.join(SPLITS)}")
    if spec.face_region is not None and spec.face_region not in K.REGIONS:
        raise ValueError(f"--face-region {spec.face_region!r}: one of {', '.join(K.REGIONS)}")


def _choose_rig(spec: TakeSpec, cat: K.Catalog) -> Rig:
    """The take's rig: --channel-names (a new rig, or checked against a known one), --rig, the subset's, or the export's kind."""
    declared = cat.subsets.get(spec.subset)
    name = spec.rig or (declared.rig if declared else None)
    if spec.channel_names is not None:
        names = read_names(spec.channel_names)
        if name is None:
            raise RigError(f"--channel-names {spec.channel_names}: name the rig these channels belong to (--rig NAME)")
        if name in BUILTIN or name in cat.rigs:
            known = cat.rig(name)
            _same_channels(known, names, str(spec.channel_names))
            return known
        return make(name, names, mouth=list(spec.mouth) or None, where=f"--channel-names {spec.channel_names}")
    if name is not None:
        return cat.rig(name)
    if spec.solver.suffix.lower() in MATRIX_SUFFIXES:
        raise RigError(f"{spec.solver}: a matrix export needs its rig (--rig NAME, --channel-names FILE)")
    fmt, _ = sniff(spec.solver, ImportOptions(), matrix_ok=True)
    if fmt == "matrix":
        raise RigError(f"{spec.solver}: no time column: a matrix export needs --rig or --channel-names, and --fps")
    return cat.rig("arkit52" if fmt == "livelink" else "faceshift51")


def _same_channels(rig: Rig, names: list[str], where: str) -> None:
    """RigError naming the first channel missing from, or extra to, the rig."""
    table = rig.lookup()
    extra = next((n for n in names if n.lower() not in table), None)
    if extra is not None:
        raise RigError(f"{where}: extra channel '{extra}': not a channel of rig {rig.name}")
    mapped = {table[n.lower()] for n in names}
    missing = next((c for i, c in enumerate(rig.channels) if i not in mapped), None)
    if missing is not None:
        raise RigError(f"{where}: missing channel '{missing}' of rig {rig.name}")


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


def _check_channels(spec: TakeSpec, rig: Rig, region: str, report: ImportReport) -> None:
    """RigError naming the first channel of the subset's rig and region that the export lacks."""
    present = set(report.channels_present)
    missing = next((c for c, rec in zip(rig.channels, rig.recorded(region)) if rec and c not in present), None)
    if missing is not None:
        raise RigError(f"{spec.solver}: missing channel '{missing}' (subset {spec.subset}: rig {rig.name}, face region {region})")


def _read_audio(audio: Path):
    import soundfile as sf

    try:
        info = sf.info(str(audio))
    except (RuntimeError, sf.LibsndfileError) as exc:
        raise AudioError(f"{audio}: not a readable audio file ({exc})") from None
    if info.frames == 0:
        raise AudioError(f"{audio}: no audio samples")
    return info


def add_take(workspace: Path, spec: TakeSpec) -> Path:
    """Check the export, its rig and the audio, then write `raw/<subset>/<take>/`; nothing is written for a rejected take."""
    _check_names(spec)
    cat = K.load(workspace)
    rig = _choose_rig(spec, cat)
    declared = cat.subsets.get(spec.subset)
    if declared is not None and declared.rig != rig.name:
        raise RigError(f"subset {spec.subset} is on rig {declared.rig}, not {rig.name}")
    if declared is not None and spec.actor and spec.actor != declared.actor:
        raise RigError(f"--actor {spec.actor}: subset {spec.subset} is actor {declared.actor}'s")
    table, report = read_export(spec.solver, rig=rig, fps=spec.fps, names_path=spec.channel_names)
    region = _region(spec, rig, report, declared)
    _check_channels(spec, rig, region, report)
    info = _read_audio(spec.audio)
    take = spec.take or re.sub(r"[^A-Za-z0-9_.-]+", "_", spec.solver.stem).strip("_.") or "take"
    if not _SAFE.match(take):
        raise ValueError(f"--take {take!r}: use letters, digits, '_', '-' and '.'")
    final = workspace / "raw" / spec.subset / take
    if final.exists():
        raise ValueError(f"{final}: a take of that name exists (choose another --take)")
    actor = declared.actor if declared else (spec.actor or spec.subset)
    decl = K.SubsetDecl(actor, rig.name, region)
    _write_take(final, spec, rig, decl, table, report, info)
    if declared is None or (rig.name not in BUILTIN and rig.name not in cat.rigs):
        K.register(cat, spec.subset, decl, rig)
    return final


def _write_take(final: Path, spec: TakeSpec, rig: Rig, decl: K.SubsetDecl, table, report: ImportReport, info) -> None:
    times = table.column("time").to_numpy()
    with durable.replacing(final, folder=True) as tmp:
        suffix = spec.solver.suffix.lower() if spec.solver.suffix.lower() in MATRIX_SUFFIXES else ".csv"
        shutil.copyfile(spec.solver, tmp / f"solver{suffix}")
        if spec.channel_names is not None or suffix in MATRIX_SUFFIXES:
            np.save(tmp / NAMES_FILE, np.array(read_names(spec.channel_names) if spec.channel_names else rig.channels))
        if rig.name not in BUILTIN:
            write_rig(tmp, rig)
        audio_name = "audio" + (spec.audio.suffix.lower() or ".wav")
        shutil.copyfile(spec.audio, tmp / audio_name)
        fps = float(spec.fps or report.fps_estimate or 30.0)
        session = Session(
            take_id=final.name, subset=spec.subset, actor_id=decl.actor, script="", face_region=decl.face_region,
            rig=rig.name, split=spec.split, fps=fps, solver=f"solver{suffix}",
            camera={"model": f"external:{report.format}", "serial": "", "source_file": spec.solver.name},
            audio=AudioInfo(audio_name, int(info.samplerate), int(info.channels), float(times[0]) + spec.audio_offset_s, 0,
                            locked=report.format == "matrix"),
            capture_start=float(times[0]), capture_end=float(times[-1]),
            counts=Counts(frames=int(table.num_rows), dropped_frames=0, audio_xruns=0), source="add-take",
        )
        session.write(tmp)


def cmd_add_take(args: argparse.Namespace) -> int:
    """CLI entry of `a2f add-take`."""
    from dag.errors import UserError

    root = Path(args.C).resolve()
    if not (root / "pipelines.yaml").is_file():
        raise UserError(f"{root}: no pipelines.yaml here (use -C WORKSPACE, or 'a2f init DIR --no-simulator')", code=2)
    for flag, path in (("--solver", args.solver), ("--audio", args.audio), ("--channel-names", args.channel_names)):
        if path is not None and not Path(path).is_file():
            raise UserError(f"{flag} {path}: no such file", code=2)
    spec = TakeSpec(Path(args.solver), Path(args.audio), args.subset, args.take, args.actor, args.rig,
                    Path(args.channel_names) if args.channel_names else None,
                    tuple(m.strip() for m in (args.mouth or "").split(",") if m.strip()), args.face_region,
                    args.fps, args.split, args.audio_offset)
    try:
        folder = add_take(root, spec)
    except (ImportError_, AudioError, RigError, ValueError) as exc:
        raise UserError(str(exc), code=2) from None
    print(f"added {folder.relative_to(root)}; `a2f -C {args.C} run` processes it")
    return 0
