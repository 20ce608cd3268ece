"""Live Link Face take folders and zip exports (`a2f add-take --livelink`, `a2f add-takes`): the take's files read
and checked, its audio decoded from the .mov, placed by the timecodes the app records, then added as any take."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import stat
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from capture.records import read_json
from dag.escape import visible

from dataset.audio import AudioError
from dataset.ingest.importer import ImportOptions, read_export, timecode_fields, timecode_rate, workspace_options
from dataset.ingest.names import ImportError_

TAKE_JSON, FRAME_LOG, AUDIO_META = "take.json", "frame_log.csv", "audio_metadata.json"
MAX_JSON_BYTES = 1 << 20  # take.json and the metadata files are a few hundred bytes
MAX_MOV_BYTES = 4 << 30  # a take's .mov (video and audio); longer takes: split them in the app
MAX_ZIP_BYTES = 8 << 30  # all members of an export zip, as their headers declare, checked before any is read
MAX_ZIP_MEMBERS = 512
MAX_WALK_ENTRIES = 100_000  # files and folders add-takes looks at under DIR
FFMPEG_TIMEOUT_S = 600
_TC = re.compile(r"^(\d{1,2}):(\d{2}):(\d{2})[:;.](\d{1,3}(?:\.\d+)?)$")
_FOLDER = re.compile(r"^(\d{8})_(.+)_(\d+)$")  # <YYYYMMDD>_<Slate>_<Take>
_DEPTH = re.compile(r"depth|\.mhaical$|\.bin$", re.I)  # a MetaHuman Animator take's depth data


class LiveLinkError(ImportError_):
    """A Live Link Face take that cannot be added; the message names the file and field."""


@dataclass
class TakeInfo:
    """take.json's fields a2f uses (checked), and the take's own names."""

    slate: str
    take: str
    subject: str
    frames: int | None
    fps: float | None  # videoTargetFrameRate
    start_tc: str | None
    end_tc: str | None
    calibrated: bool | None
    device_model: str
    app_version: str
    date: str


@dataclass
class Files:
    """The take's files chosen by name (basenames in the take folder)."""

    csv: str
    csv_kind: str  # calibrated | plain
    mov: str
    frame_log: str | None
    audio_meta: str | None
    notes: list[str] = field(default_factory=list)


def seconds(code: str, fps: float, where: str) -> float:
    """Seconds of day from `HH:MM:SS:FF(.fff)` at `fps` frames a second; LiveLinkError naming `where` otherwise."""
    m = _TC.match(code.strip()) if isinstance(code, str) else None
    if not m:
        raise LiveLinkError(f"{where}: {code!r} is not a timecode HH:MM:SS:FF")
    h, mi, s, f = (float(g) for g in m.groups())
    if mi >= 60 or s >= 60 or f >= fps:
        raise LiveLinkError(f"{where}: {code!r} is not a timecode at {fps:g} fps")
    return h * 3600 + mi * 60 + s + f / fps


def day_diff(a: float, b: float) -> float:
    """a - b in seconds of day, across midnight."""
    d = a - b
    return d - 86400 if d > 43200 else d + 86400 if d < -43200 else d


def _text(doc: dict, key: str, where: str, default: str = "") -> str:
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise LiveLinkError(f"{where}: field {key}: expected text, got {json.dumps(value)[:40]}")
    return str(value)


def take_info(doc: object, where: str, folder_name: str) -> TakeInfo:
    """take.json checked: names, frame count, rate, timecodes; slate and take from the folder's name when absent."""
    if not isinstance(doc, dict):
        raise LiveLinkError(f"{where}: expected a JSON object")
    m = _FOLDER.match(folder_name)
    frames, fps, calibrated = doc.get("frames"), doc.get("videoTargetFrameRate"), doc.get("calibrated")
    if frames is not None and (isinstance(frames, bool) or not isinstance(frames, int) or frames < 0):
        raise LiveLinkError(f"{where}: field frames: {json.dumps(frames)[:40]} is not a frame count")
    if fps is not None and (isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= 240):
        raise LiveLinkError(f"{where}: field videoTargetFrameRate: {json.dumps(fps)[:40]} is not a rate (1-240)")
    if calibrated is not None and not isinstance(calibrated, bool):
        raise LiveLinkError(f"{where}: field calibrated: {json.dumps(calibrated)[:40]} is not true or false")
    codes = {}
    for key in ("startTimecode", "endTimecode"):
        value = doc.get(key)
        if value is not None:
            seconds(value, float(fps or 60), f"{where}: field {key}")
        codes[key] = value
    slate = _text(doc, "slate", where, m.group(2) if m else "")
    take = _text(doc, "take", where, m.group(3) if m else "")
    return TakeInfo(slate, take, _text(doc, "subject", where), frames, None if fps is None else float(fps),
                    codes["startTimecode"], codes["endTimecode"], calibrated, _text(doc, "deviceModel", where),
                    _text(doc, "appVersion", where), m.group(1) if m else "")


def choose_files(names: list[str], where: str, info: TakeInfo) -> Files:
    """The performance CSV (`_cal.csv`, else the plain one; `_neutral`/`_raw` never), the .mov and the metadata."""
    lower = {n.lower(): n for n in names}
    csvs = sorted(n for n in names if n.lower().endswith(".csv") and n.lower() != FRAME_LOG)
    cal = [n for n in csvs if n.lower().endswith("_cal.csv")]
    aside = [n for n in csvs if n.lower().endswith(("_neutral.csv", "_raw.csv"))]
    plain = [n for n in csvs if n not in cal and n not in aside]
    if not csvs:
        if any(_DEPTH.search(n) for n in names):
            raise LiveLinkError(f"{where}: a MetaHuman Animator take (depth data, no blendshape CSV): a2f reads "
                                f"takes recorded in the app's Live Link (ARKit) mode")
        raise LiveLinkError(f"{where}: no blendshape CSV (<Slate>_<Take>_<Subject>.csv) in the take")
    if not cal and not plain:
        raise LiveLinkError(f"{where}: only {', '.join(aside)}: a neutral pose or raw curves, not used as the "
                            f"performance (no _cal.csv or plain CSV)")
    pool, kind = (cal, "calibrated") if cal else (plain, "plain")
    csv = _one(pool, f"{info.slate}_{info.take}", where, "blendshape CSV")
    stem = re.sub(r"_cal$", "", csv[:-4], flags=re.I)
    movs = sorted(n for n in names if n.lower().endswith(".mov"))
    if not movs:
        raise LiveLinkError(f"{where}: no .mov (the take's audio is in its video)")
    mov = _one(movs, stem, where, ".mov")
    notes = []
    if info.calibrated and kind != "calibrated":
        notes.append(f"take.json says calibrated but there is no _cal.csv: {csv} used")
    return Files(csv, kind, mov, lower.get(FRAME_LOG), lower.get(AUDIO_META), notes)


def _one(pool: list[str], stem: str, where: str, what: str) -> str:
    if len(pool) == 1:
        return pool[0]
    named = [n for n in pool if n.lower().startswith(stem.lower())] if stem.strip("_") else []
    if len(named) == 1:
        return named[0]
    raise LiveLinkError(f"{where}: {len(pool)} {what} files ({', '.join(pool[:4])}): keep one per take")


@dataclass
class MovInfo:
    """What ffmpeg says about a .mov: its audio, its timecode and its video rate."""

    audio: str  # the audio stream's description; empty: none
    timecode: str | None
    fps: float | None


_READ_MOV = ["-protocol_whitelist", "file", "-f", "mov", "-i"]  # the QuickTime demuxer whatever the bytes say (never
# concat, hls or another format that opens files it names), reading local files only


def ffmpeg() -> str:
    """The ffmpeg binary that imageio-ffmpeg ships."""
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def probe_mov(mov: Path, shown: str) -> MovInfo:
    """The .mov's streams and timecode, from ffmpeg's reading of its header."""
    size = mov.stat().st_size
    if size > MAX_MOV_BYTES:
        raise LiveLinkError(f"{shown}: {size / 1e9:.1f} GB, more than the {MAX_MOV_BYTES / 1e9:.1f} GB a take's .mov may be")
    proc = _ffmpeg(["-hide_banner", "-nostdin", *_READ_MOV, f"file:{mov.resolve()}"], shown)
    text = proc.stderr
    if "Input #0" not in text:
        raise LiveLinkError(f"{shown}: not a readable movie ({_last(text)})")
    audio = re.search(r"Stream #\d+:\d+\S*: Audio: ([^\n]+)", text)
    tc = re.search(r"^\s*timecode\s*:\s*(\S+)\s*$", text, re.M)
    fps = re.search(r"Video: [^\n]*?, ([\d.]+) fps", text)
    return MovInfo(audio.group(1).strip() if audio else "", tc.group(1) if tc else None,
                   float(fps.group(1)) if fps else None)


def decode_audio(mov: Path, out: Path, shown: str, limit: int) -> None:
    """The .mov's first audio track as mono 44.1 kHz 16-bit PCM in `out` (at most `limit` bytes), its sample 0 at the
    movie's time 0 (the first video frame, which the timecodes name): a track starting later is padded with silence,
    an encoder's priming samples are dropped."""
    proc = _ffmpeg(["-hide_banner", "-nostdin", "-v", "error", *_READ_MOV, f"file:{mov.resolve()}", "-map", "0:a:0",
                    "-vn", "-map_metadata", "-1", "-af", "aresample=async=1:first_pts=0", "-ac", "1", "-ar", "44100",
                    "-c:a", "pcm_s16le", "-fflags", "+bitexact", "-flags:a", "+bitexact", "-fs", str(limit),
                    "-f", "wav", "-y", f"file:{out}"], shown)
    if proc.returncode != 0 or not out.is_file() or out.stat().st_size <= 44:
        raise LiveLinkError(f"{shown}: its audio could not be decoded ({_last(proc.stderr)})")
    if out.stat().st_size >= limit:
        raise LiveLinkError(f"{shown}: its audio decodes to more than import.max_bytes ({limit / 1e9:.1f} GB)")


def _ffmpeg(args: list[str], shown: str) -> subprocess.CompletedProcess:
    try:
        return subprocess.run([ffmpeg(), *args], capture_output=True, text=True, errors="replace",
                              timeout=FFMPEG_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        raise LiveLinkError(f"{shown}: ffmpeg took over {FFMPEG_TIMEOUT_S} s reading it") from None


def _last(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return (lines[-1] if lines else "no message")[:160]


@dataclass
class Placement:
    """The audio's first sample against the curves' first row, and how that was found."""

    offset_s: float
    how: str
    timecodes: dict[str, str | None]
    notes: list[str]


def place(info: TakeInfo, csv_first: str, t_csv: float, csv_rate: float, mov: MovInfo, audio_tc: str | None,
          log_tc: str | None, max_s: float) -> Placement:
    """The audio's offset from the curves: the audio's start timecode (audio_metadata.json, else the .mov's, else
    take.json's startTimecode, else frame_log.csv's first) minus `t_csv`, the CSV's first row as import reads it.
    Every timecode is read at `csv_rate`, the rate import reads the CSV's at; a take.json videoTargetFrameRate
    that disagrees with it is refused."""
    if info.fps is not None and abs(info.fps - csv_rate) > 0.01 * csv_rate:
        raise LiveLinkError(f"take.json field videoTargetFrameRate: {info.fps:g} fps, but the CSV's timecodes are read "
                            f"at {csv_rate:g} fps (set import.livelink_timecode_fps to the take's rate)")
    rate = csv_rate
    starts = [("audio_metadata.json timecode", audio_tc, rate), (".mov timecode", mov.timecode, rate),
              ("take.json startTimecode", info.start_tc, rate), ("frame_log.csv first timecode", log_tc, rate)]
    timecodes = {"take_start": info.start_tc, "take_end": info.end_tc, "csv_first": csv_first, "mov": mov.timecode,
                 "audio_metadata": audio_tc, "frame_log_first": log_tc}
    given = [(name, code, r) for name, code, r in starts if code]
    if not given:
        return Placement(0.0, "no timecode for the audio (no startTimecode, no .mov timecode): paired from the "
                              "CSV's first row", timecodes, ["no audio timecode: paired from the first row"])
    name, code, r = given[0]
    offset = day_diff(seconds(code, r, name), t_csv)
    notes = []
    for other, oc, orate in given[1:]:
        gap = day_diff(seconds(oc, orate, other), seconds(code, r, name))
        if abs(gap) > 1.0 / min(r, orate) + 1e-6:
            notes.append(f"{other} {oc} is {gap * 1000:+.0f} ms from {name} {code} (used)")
    if abs(offset) > max_s:
        raise LiveLinkError(f"{name} {code} is {offset:+.3f} s from the CSV's first Timecode {csv_first}: more than "
                            f"import.max_duration_gap_s ({max_s:g} s)")
    how = (f"timecodes: {name} {code} ({r:g} fps) against the CSV's first Timecode {csv_first} ({csv_rate:g} fps): "
           f"the audio starts {offset * 1000:+.1f} ms from the curves' first row")
    return Placement(offset, how, timecodes, notes)


@dataclass
class Source:
    """One take's files: a folder on disk, or a folder inside an export zip, its members extracted into `tmp` on demand."""

    shown: str  # the folder, or ZIP:FOLDER/ (what messages name)
    names: list[str]
    folder_name: str
    tmp: Path
    origin: str = ""  # what livelink.json records: the folder's name, or ZIPNAME:FOLDER/ (never where it sits)
    folder: Path | None = None
    zf: zipfile.ZipFile | None = None
    members: dict[str, zipfile.ZipInfo] = field(default_factory=dict)

    def where(self, name: str) -> str:
        """How messages name one of the take's files."""
        return f"{self.shown}{name}" if self.zf is not None else str(Path(self.shown) / name)

    def path(self, name: str, limit: int) -> Path:
        """A file of the take on disk, at most `limit` bytes (a zip member extracted, bounded, into `tmp`)."""
        if self.folder is not None:
            path = self.folder / name
            if path.stat().st_size > limit:
                raise LiveLinkError(f"{path}: more than the {limit / 1e9:.1f} GB allowed for it")
            return path
        info, dst = self.members[name], self.tmp / name
        if info.file_size > limit:
            raise LiveLinkError(f"{self.where(name)}: {info.file_size / 1e9:.1f} GB, more than the {limit / 1e9:.1f} "
                                f"GB allowed for it")
        if not dst.exists():
            _extract(self.zf, info, dst, min(limit, info.file_size), self.where(name))
        return dst

    def read_json(self, name: str) -> object:
        """A small JSON file of the take, parsed; LiveLinkError naming it otherwise."""
        return read_json(self.path(name, MAX_JSON_BYTES), LiveLinkError)


def _extract(zf: zipfile.ZipFile, info: zipfile.ZipInfo, dst: Path, limit: int, where: str) -> None:
    """Copy one member to `dst`, never more than `limit` bytes whatever its header says."""
    done = 0
    try:
        with zf.open(info) as src, open(dst, "xb") as out:
            while block := src.read(1 << 20):
                done += len(block)
                if done > limit:
                    raise LiveLinkError(f"{where}: holds more than its header's {limit} bytes")
                out.write(block)
    except (zipfile.BadZipFile, NotImplementedError, RuntimeError, EOFError) as exc:
        raise LiveLinkError(f"{where}: unreadable zip member ({str(exc)[:100]})") from None


def folder_source(folder: Path, tmp: Path) -> Source:
    """A take folder as the app writes it; LiveLinkError for a link in it (never followed, as in a zip)."""
    with os.scandir(folder) as it:
        entries = sorted(it, key=lambda e: e.name)
    link = next((e.name for e in entries if e.is_symlink()), None)
    if link is not None:
        raise LiveLinkError(f"{folder / link}: a link: refused (copy the file into the take folder)")
    names = [e.name for e in entries if e.is_file(follow_symlinks=False)]
    if TAKE_JSON not in names:
        raise LiveLinkError(f"{folder}: no {TAKE_JSON} (not a Live Link Face take folder)")
    return Source(str(folder), names, folder.name, tmp, folder=folder, origin=folder.name)


def zip_sources(zf: zipfile.ZipFile, shown: str, tmp: Path) -> list[Source]:
    """The take folders of an export zip (each a folder holding take.json), after checking every member's name,
    kind and size from the zip's directory; nothing is extracted here."""
    infos = zf.infolist()
    if len(infos) > MAX_ZIP_MEMBERS:
        raise LiveLinkError(f"{shown}: {len(infos)} members, more than {MAX_ZIP_MEMBERS} (not one day's takes)")
    total = sum(i.file_size for i in infos)
    if total > MAX_ZIP_BYTES:
        raise LiveLinkError(f"{shown}: {total / 1e9:.1f} GB uncompressed, more than {MAX_ZIP_BYTES / 1e9:.1f} GB")
    groups: dict[str, dict[str, zipfile.ZipInfo]] = {}
    for info in infos:
        name = _member_name(info, shown)
        if name is None:
            continue
        parent, base = name.rpartition("/")[0], name.rpartition("/")[2]
        group = groups.setdefault(parent + "/" if parent else "", {})
        if base in group:
            raise LiveLinkError(f"{shown}: member {name!r} appears twice")
        group[base] = info
    takes = sorted(p for p, g in groups.items() if TAKE_JSON in g)
    if not takes:
        raise LiveLinkError(f"{shown}: no {TAKE_JSON} inside (not a Live Link Face export)")
    out = []
    for prefix in takes:
        sub = tmp / f"z{len(out)}"
        sub.mkdir()
        folder_name = PurePosixPath(prefix).name or Path(shown).stem
        out.append(Source(f"{shown}:{prefix}", sorted(groups[prefix]), folder_name, sub, zf=zf, members=groups[prefix],
                          origin=f"{Path(shown).name}:{prefix}"))
    return out


def _member_name(info: zipfile.ZipInfo, shown: str) -> str | None:
    """The member's name when it is a plain file inside the zip (None for a folder); LiveLinkError for an absolute
    path, a '..' part, a link or an encrypted member."""
    name = info.filename
    parts = name.replace("\\", "/").split("/")
    if name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name) or "\\" in name or ".." in parts or "\0" in name:
        raise LiveLinkError(f"{shown}: member {name[:80]!r} names a path outside the zip's folder: refused")
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise LiveLinkError(f"{shown}: member {name[:80]!r} is a link: refused")
    if info.is_dir():
        return None
    if info.flag_bits & 0x1:
        raise LiveLinkError(f"{shown}: member {name[:80]!r} is encrypted")
    return "/".join(p for p in parts if p not in ("", ".")) or None  # `./take.json` as `take.json`


@dataclass
class Prepared:
    """A take read and checked, its audio decoded: what add_take needs, and its record."""

    csv: Path
    wav: Path
    info: TakeInfo
    placement: Placement
    record: dict


def prepare(src: Source, opts: ImportOptions) -> Prepared:
    """Read take.json, pick the CSV and the .mov, check the frame count, decode the audio and place it."""
    from capture.rigs import builtin

    info = take_info(src.read_json(TAKE_JSON), src.where(TAKE_JSON), src.folder_name)
    files = choose_files(src.names, src.shown, info)
    csv = src.path(files.csv, opts.max_bytes)
    table, report = read_export(csv, opts, rig=builtin("arkit52"))
    notes = list(files.notes)
    if info.frames is not None and report.rows_in != info.frames:
        if report.rows_in != info.frames + 1:
            raise LiveLinkError(f"{src.where(files.csv)}: {report.rows_in} rows, but take.json field frames is "
                                f"{info.frames} (the app writes as many rows, or one more)")
        notes.append(f"the CSV holds one row more than take.json frames ({info.frames}): kept")
    mov_where = src.where(files.mov)
    mov = src.path(files.mov, MAX_MOV_BYTES)
    movinfo = probe_mov(mov, mov_where)
    if not movinfo.audio:
        raise LiveLinkError(f"{mov_where}: no audio track (record with the app's audio on, or add the take with "
                            f"--solver and --audio)")
    wav = src.tmp / "audio.wav"
    decode_audio(mov, wav, mov_where, opts.max_bytes)
    audio_tc = _audio_timecode(src, files.audio_meta)
    log_tc = _first_timecode(src, files.frame_log, opts.max_bytes)
    first, csv_rate = _csv_timecodes(csv, opts.livelink_timecode_fps)
    t0 = float(table.column("time")[0].as_py())
    placed = place(info, first, t0, csv_rate, movinfo, audio_tc, log_tc, opts.max_duration_gap_s)
    record = {"source": src.origin or src.folder_name, "slate": info.slate, "take": info.take, "subject": info.subject,
              "date": info.date, "app_version": info.app_version, "device_model": info.device_model,
              "calibrated": info.calibrated, "csv": files.csv, "csv_kind": files.csv_kind, "mov": files.mov,
              "mov_audio": movinfo.audio, "frames": info.frames, "csv_rows": report.rows_in,
              "video_fps": info.fps, "timecodes": placed.timecodes, "audio_offset_s": round(placed.offset_s, 6),
              "placement": placed.how, "notes": notes + placed.notes}
    return Prepared(csv, wav, info, placed, record)


def _audio_timecode(src: Source, name: str | None) -> str | None:
    """audio_metadata.json's start timecode, when it has one."""
    if name is None:
        return None
    doc = src.read_json(name)
    for key in ("startTimecode", "timecode", "startTimeCode"):
        value = doc.get(key) if isinstance(doc, dict) else None
        if isinstance(value, str) and _TC.match(value.strip()):
            return value.strip()
    return None


def _first_timecode(src: Source, name: str | None, limit: int) -> str | None:
    """The first timecode in frame_log.csv's first lines, when it has one."""
    if name is None:
        return None
    with open(src.path(name, limit), encoding="utf-8", errors="replace") as fh:
        for _ in range(3):
            for cell in fh.readline(1 << 16).strip().split(","):
                if _TC.match(cell.strip()):
                    return cell.strip()
    return None


def _csv_timecodes(csv: Path, fps: float) -> tuple[str, float]:
    """The CSV's first Timecode as written, and the rate import reads its Timecodes at (`fps`, or told from them:
    dataset.ingest.importer.timecode_rate; read_export has checked them)."""
    import csv as csvmod

    import numpy as np

    with open(csv, encoding="utf-8-sig", newline="") as fh:
        rows = csvmod.reader(fh)
        header = next(rows)
        col = [h.strip().lower() for h in header].index("timecode")
        codes = [row[col].strip() for row in rows if len(row) > col]
    return codes[0], timecode_rate(timecode_fields(np.array(codes, dtype=object), csv), fps, csv)


def label(text: str, fallback: str) -> str:
    """`text` as a subset or take name: runs of other characters as '_', no '..', at most 64 characters."""
    s = re.sub(r"\.{2,}", ".", re.sub(r"[^A-Za-z0-9_.-]+", "_", text))
    s = s.strip("_.-")[:64].strip("_.-")
    return s or fallback


@dataclass
class Wanted:
    """What the user said about the takes (add-take / add-takes flags); None: from the take."""

    subset: str | None = None
    take: str | None = None
    actor: str | None = None
    split: str | None = None
    face_region: str | None = None
    rig: str | None = None


def add_source(workspace: Path, src: Source, wanted: Wanted) -> tuple[Path, Prepared]:
    """Add one Live Link take to the workspace through add_take (all or nothing); LiveLinkError naming its files."""
    from capture.rigs import RigError

    from dataset.ingest.addtake import TakeSpec, add_take

    prep = None
    try:
        prep = prepare(src, workspace_options(workspace))
        info = prep.info
        if not wanted.subset and not info.slate:
            raise LiveLinkError(f"{src.where(TAKE_JSON)}: no slate, and the folder is not named "
                                f"<YYYYMMDD>_<Slate>_<Take>: give --subset and --take")
        subset = wanted.subset or label(info.slate, "livelink")
        take = wanted.take or label(f"{info.slate}_{info.take}" if info.take else src.folder_name, "take")
        camera = {"device_model": info.device_model, "app_version": info.app_version, "subject": info.subject}
        spec = TakeSpec(prep.csv, prep.wav, subset, take, wanted.actor, wanted.rig, split=wanted.split,
                        face_region=wanted.face_region, audio_offset_s=prep.placement.offset_s,
                        placement=prep.placement.how, camera=camera,
                        records={"livelink.json": json.dumps(prep.record, indent=2) + "\n"})
        return add_take(workspace, spec), prep
    except (ImportError_, AudioError, RigError, ValueError) as exc:
        text = str(exc)
        if prep is not None:
            text = text.replace(str(prep.wav), f"{src.where(prep.record['mov'])} (its audio)")
        if src.zf is not None:
            text = text.replace(str(src.tmp) + "/", src.shown).replace(str(src.tmp), src.shown)
        raise LiveLinkError(text) from None


def open_sources(path: Path, tmp: Path, stack: contextlib.ExitStack, links: bool = True) -> list[Source]:
    """The takes at `path`: a take folder, or an export zip (kept open on `stack`); `links` False: a link refused."""
    if not links and path.is_symlink():
        raise LiveLinkError(f"{path}: a link: refused (add-takes follows no links; name its target)")
    if path.is_dir():
        return [folder_source(path, tmp)]
    size = path.stat().st_size
    if size > MAX_ZIP_BYTES:
        raise LiveLinkError(f"{path}: {size / 1e9:.1f} GB, more than {MAX_ZIP_BYTES / 1e9:.1f} GB")
    try:
        zf = stack.enter_context(zipfile.ZipFile(path))
    except (zipfile.BadZipFile, OSError) as exc:
        raise LiveLinkError(f"{path}: not a take folder or a readable zip ({str(exc)[:80]})") from None
    return zip_sources(zf, str(path), tmp)


def find_takes(top: Path) -> list[Path]:
    """Take folders (holding take.json) and LiveLinkFace_*.zip exports under `top`, links not followed."""
    found, seen = [], 0
    for dirpath, dirnames, filenames in os.walk(top, followlinks=False):
        seen += len(dirnames) + len(filenames)
        if seen > MAX_WALK_ENTRIES:
            raise LiveLinkError(f"{top}: more than {MAX_WALK_ENTRIES} files and folders under it: point at one day")
        here = Path(dirpath)
        if TAKE_JSON in filenames:
            found.append(here)
            dirnames[:] = []
            continue
        dirnames.sort()
        found += [here / f for f in sorted(filenames)  # links too: open_sources refuses them, naming them
                  if f.lower().startswith("livelinkface_") and f.lower().endswith(".zip")
                  and ((here / f).is_symlink() or (here / f).is_file())]
    return sorted(found)


def _none_found(top: Path) -> str:
    """The line saying no take was found under `top` (find_takes found none), with the folders it skipped."""
    skipped = sum(1 for here, dirnames, _ in os.walk(top, followlinks=False) for d in dirnames
                  if not os.path.islink(os.path.join(here, d)))
    why = f"; {skipped} folder{'s' if skipped != 1 else ''} without {TAKE_JSON} skipped" if skipped else ""
    return visible(f"{top}: no Live Link Face take folders (with {TAKE_JSON}) or LiveLinkFace_*.zip exports under it{why}")


def _added_line(root: Path, folder: Path, src: Source, prep: Prepared) -> str:
    """The one line saying a take was added (names and notes shown escaped: a newline in one stays `\\n`)."""
    notes = "; ".join(prep.record["notes"])
    return visible(f"added {folder.relative_to(root)} from {src.shown} ({prep.record['csv_kind']} CSV, audio "
                   f"{prep.placement.offset_s * 1000:+.1f} ms from the curves{', ' + notes if notes else ''})")


def _workspace(args: argparse.Namespace) -> Path:
    from dag.errors import UserError

    root = Path(args.C).resolve()
    if not (root / "pipelines.yaml").is_file():
        raise UserError(f"{root}: no pipelines.yaml here (use -C WORKSPACE, or 'a2f init DIR --no-simulator')", code=2)
    return root


def cmd_add_livelink(args: argparse.Namespace) -> int:
    """CLI entry of `a2f add-take --livelink FOLDER_OR_ZIP`."""
    from dag.errors import UserError

    root = _workspace(args)
    for flag, value in (("--solver", args.solver), ("--audio", args.audio), ("--channel-names", args.channel_names),
                        ("--fps", args.fps), ("--mouth", args.mouth), ("--audio-offset", args.audio_offset or None)):
        if value is not None:
            raise UserError(f"{flag}: not with --livelink (the take's CSV, audio and timecodes say it)", code=2)
    path = Path(args.livelink)
    if not path.exists():
        raise UserError(f"--livelink {path}: no such folder or file", code=2)
    wanted = Wanted(args.subset, args.take, args.actor, args.split, args.face_region, args.rig)
    try:
        with tempfile.TemporaryDirectory(prefix="a2f-livelink-") as tmp, contextlib.ExitStack() as stack:
            sources = open_sources(path, Path(tmp), stack)
            if len(sources) != 1:
                raise LiveLinkError(f"{path}: {len(sources)} takes inside: add them with a2f add-takes")
            folder, prep = add_source(root, sources[0], wanted)
    except ValueError as exc:
        raise UserError(str(exc), code=2) from None
    except OSError as exc:
        raise UserError(f"{exc.filename or path}: {exc.strerror or exc}; nothing was added", code=2) from None
    print(_added_line(root, folder, sources[0], prep))
    return 0


def cmd_add_takes(args: argparse.Namespace) -> int:
    """CLI entry of `a2f add-takes DIR`: every take folder and export zip under DIR, one line each; 1 if any was refused."""
    from dag.errors import UserError

    root = _workspace(args)
    top = Path(args.dir)
    if not top.is_dir():
        raise UserError(f"{top}: no such folder", code=2)
    try:
        entries = find_takes(top)
    except LiveLinkError as exc:
        raise UserError(str(exc), code=2) from None
    if not entries:
        raise UserError(_none_found(top), code=2)
    wanted = Wanted(args.subset, None, args.actor, args.split)
    added = refused = 0
    for entry in entries:
        with tempfile.TemporaryDirectory(prefix="a2f-livelink-") as tmp, contextlib.ExitStack() as stack:
            try:
                sources = open_sources(entry, Path(tmp), stack, links=False)
            except (ValueError, OSError) as exc:
                refused += 1
                print(f"refused {visible(entry)}: {_reason(exc, str(entry))}", flush=True)
                continue
            for src in sources:
                try:
                    folder, prep = add_source(root, src, wanted)
                except (ValueError, OSError) as exc:
                    refused += 1
                    print(f"refused {visible(src.shown)}: {_reason(exc, src.shown)}", flush=True)
                    continue
                added += 1
                print(_added_line(root, folder, src, prep), flush=True)
    print(f"add-takes: {added} added, {refused} refused, of {added + refused} takes under {visible(top)}")
    return 1 if refused else 0


def _reason(exc: Exception, shown: str) -> str:
    """The one-line reason a take was refused (names escaped), without repeating the take's name in front."""
    if isinstance(exc, OSError) and not isinstance(exc, ValueError):
        text = f"{exc.filename or shown}: {exc.strerror or exc}"
    else:
        text = str(exc)
    text, shown = visible(text), visible(shown)
    rest = text[len(shown):] if text.startswith(shown) else ""
    return rest.lstrip(":/ ") if rest[:1] in (":", "/") or (rest and shown.endswith(("/", ":"))) else text
