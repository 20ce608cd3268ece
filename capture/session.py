"""session.json: the versioned record of one capture take, written once here and read by later stages."""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dag.errors import InputError

SCHEMA_VERSION = 3  # 2: rig and split fields (version 1 read as faceshift51, unpinned); 3: solver_time_shift_s (older: 0)
# sources recorded by a rig: their `frame` is a camera's sequence number (its period is fitted) and they record an
# audio clock
RIG_SOURCES = ("capture", "replay", "simulate")
SUBSETS = ("F1", "F2", "F3", "F4", "M1", "M2")  # the subsets the synthetic performer can play
SPLITS = ("train", "validation", "test")


_NUMBER = (int, float)
_TYPES = {  # field -> accepted JSON types (bool is never a number here)
    "take_id": str, "subset": str, "actor_id": str, "script": str, "face_region": str, "rig": str,
    "split": (str, type(None)), "fps": _NUMBER, "camera": dict, "calibration": (dict, type(None)),
    "capture_start": _NUMBER, "capture_end": _NUMBER, "solver": str, "solver_time_shift_s": _NUMBER, "video": dict, "source": str, "state": str,
    "audio.file": str, "audio.sample_rate": int, "audio.channels": int, "audio.first_sample_time": _NUMBER,
    "audio.xruns": int, "audio.locked": bool, "audio.placement": str, "counts.frames": int, "counts.dropped_frames": int,
    "counts.audio_xruns": int, **{f"counts.{k}": (int, type(None)) for k in ("duplicated_packets", "reordered_packets",
                                                                           "refused_packets", "undecodable_packets")},
}


def _check_types(session: "Session", path: Path) -> None:
    for key, kinds in _TYPES.items():
        obj = session
        for part in key.split("."):
            obj = getattr(obj, part)
        bad_bool = isinstance(obj, bool) and kinds is not bool
        if bad_bool or not isinstance(obj, kinds):
            names = " or ".join(k.__name__.replace("NoneType", "null") for k in (kinds if isinstance(kinds, tuple) else (kinds,)))
            raise SessionError(f"{path}: field {key}: {json.dumps(obj)[:40]} is not {names}")
    for key in ("fps", "capture_start", "capture_end", "solver_time_shift_s", "audio.first_sample_time"):
        obj = session
        for part in key.split("."):
            obj = getattr(obj, part)
        if obj != obj or obj in (float("inf"), float("-inf")):
            raise SessionError(f"{path}: field {key}: must be a finite number")


_LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def check_label(flag: str, value: str) -> str:
    """A subset, actor, take or rig name usable as one folder name; ValueError naming the flag otherwise."""
    if not isinstance(value, str) or not _LABEL.match(value) or ".." in value:
        raise ValueError(f"{flag} {value!r}: use letters, digits, '_', '-' and '.' (no path separators)")
    return value


class SessionError(InputError):
    """A session folder or session.json that cannot be used; the message names file and field."""


@dataclass
class AudioInfo:
    """The host microphone recording."""

    file: str = "audio.wav"
    sample_rate: int = 48000
    channels: int = 1
    first_sample_time: float = 0.0  # capture clock, seconds, as the host measured it
    xruns: int = 0
    locked: bool = False  # the export's frames are counted from this audio's first sample: checked, never shifted
    placement: str = ""  # how first_sample_time was found when not stamped by the host (written only when set)


@dataclass
class Counts:
    """Frame and audio bookkeeping."""

    frames: int = 0
    dropped_frames: int = 0
    audio_xruns: int = 0
    # a streamed capture's packets (Live Link Face; written only when counted): the same frame time again, arrived
    # after a later frame, from a second device (or at another rate) on the port, not a face packet at all
    duplicated_packets: int | None = None
    reordered_packets: int | None = None
    refused_packets: int | None = None
    undecodable_packets: int | None = None


@dataclass
class Session:
    """Everything about one take that later stages need, except the media themselves."""

    take_id: str
    subset: str
    actor_id: str
    script: str
    face_region: str  # "lower" | "upper" | "full": which of the rig's channels the take records
    rig: str = "faceshift51"  # a built-in rig, or the one in the take's rig.json
    split: str | None = None  # pinned split (train | validation | test); None: assigned when sharded
    fps: float = 30.0
    camera: dict[str, Any] = field(default_factory=lambda: {"model": "unknown", "serial": ""})
    calibration: dict[str, Any] | None = None
    audio: AudioInfo = field(default_factory=AudioInfo)
    capture_start: float = 0.0
    capture_end: float = 0.0
    counts: Counts = field(default_factory=Counts)
    solver: str = "solver.csv"
    solver_time_shift_s: float = 0.0  # added to the export's times to put them on the capture clock (attach-solver)
    video: dict[str, str] = field(default_factory=dict)  # stream name -> file, empty when no video
    source: str = "capture"  # capture | replay | simulate | add-take | livelink (the app's stream, a2f capture --livelink)
    state: str = "complete"  # recording (a crash left it; `a2f capture --recover`) | complete | recovered
    schema_version: int = SCHEMA_VERSION

    def to_json(self) -> str:
        """Canonical JSON text."""
        doc = asdict(self)
        if not doc["audio"]["placement"]:  # unset: session.json as before the field existed
            del doc["audio"]["placement"]
        doc["counts"] = {k: v for k, v in doc["counts"].items() if v is not None}  # packet counts: streamed takes only
        return json.dumps(doc, indent=2, sort_keys=False) + "\n"

    def write(self, folder: Path) -> Path:
        """Write session.json into a take folder (durably: a crash leaves the old or the new)."""
        from dag import durable

        path = folder / "session.json"
        durable.write_text(path, self.to_json())
        return path

    @classmethod
    def read(cls, folder: Path) -> "Session":
        """Read and check a take's session.json; SessionError names the field at fault."""
        from .records import read_json

        path = folder / "session.json"
        doc = read_json(path, SessionError, "missing (not a session folder)")
        if not isinstance(doc, dict):
            raise SessionError(f"{path}: expected a JSON object")
        version = doc.get("schema_version")
        if version in (1, 2):
            doc["schema_version"] = SCHEMA_VERSION
        elif version != SCHEMA_VERSION:
            raise SessionError(f"{path}: field schema_version: {version!r} is not supported (expected {SCHEMA_VERSION})")
        try:
            audio = AudioInfo(**doc.pop("audio", {}))
            counts = Counts(**doc.pop("counts", {}))
            session = cls(audio=audio, counts=counts, **doc)
        except TypeError as exc:
            raise SessionError(f"{path}: {exc}") from None
        _check_types(session, path)
        if session.face_region not in ("lower", "upper", "full"):
            raise SessionError(f"{path}: field face_region: {session.face_region!r} is not 'lower', 'upper' or 'full'")
        if session.split is not None and session.split not in SPLITS:
            raise SessionError(f"{path}: field split: {session.split!r} is not one of {', '.join(SPLITS)}")
        if not isinstance(session.video, dict):
            raise SessionError(f"{path}: field video: expected an object of stream name -> file")
        files = [("solver", session.solver), ("audio.file", session.audio.file)]
        for name, value in [*files, *((f"video.{k}", v) for k, v in session.video.items())]:
            if not isinstance(value, str) or not value or "/" in value or "\\" in value or value in (".", ".."):
                raise SessionError(f"{path}: field {name}: {value!r} must name a file inside the take folder")
        if not session.fps or session.fps <= 0:
            raise SessionError(f"{path}: field fps: must be positive")
        return session
