"""session.json: the versioned record of one capture take, written once here and read by later stages."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 2  # 2: rig and split fields (version 1 records read as faceshift51, split unpinned)
SUBSETS = ("F1", "F2", "F3", "F4", "M1", "M2")  # the subsets the synthetic performer can play
SPLITS = ("train", "validation", "test")


class SessionError(ValueError):
    """A session folder or session.json that cannot be used; the message names file and field."""

    user_facing = True


@dataclass
class AudioInfo:
    """The host microphone recording."""

    file: str = "audio.wav"
    sample_rate: int = 48000
    channels: int = 1
    first_sample_time: float = 0.0  # capture clock, seconds, as the host measured it
    xruns: int = 0
    locked: bool = False  # the export's frames are counted from this audio's first sample: checked, never shifted


@dataclass
class Counts:
    """Frame and audio bookkeeping."""

    frames: int = 0
    dropped_frames: int = 0
    audio_xruns: int = 0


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
    video: dict[str, str] = field(default_factory=dict)  # stream name -> file, empty when no video
    source: str = "capture"  # capture | replay | simulate | add-take
    state: str = "complete"  # recording (a crash left it; `a2f capture --recover`) | complete | recovered
    schema_version: int = SCHEMA_VERSION

    def to_json(self) -> str:
        """Canonical JSON text."""
        return json.dumps(asdict(self), indent=2, sort_keys=False) + "\n"

    def write(self, folder: Path) -> Path:
        """Write session.json into a take folder (atomically: a crash leaves the old or the new)."""
        import os

        path = folder / "session.json"
        tmp = folder / ".session.json.tmp"
        tmp.write_text(self.to_json(), encoding="utf-8")
        os.replace(tmp, path)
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
        if version == 1:
            doc["schema_version"] = SCHEMA_VERSION
        elif version != SCHEMA_VERSION:
            raise SessionError(f"{path}: field schema_version: {version!r} is not supported (expected {SCHEMA_VERSION})")
        try:
            audio = AudioInfo(**doc.pop("audio", {}))
            counts = Counts(**doc.pop("counts", {}))
            session = cls(audio=audio, counts=counts, **doc)
        except TypeError as exc:
            raise SessionError(f"{path}: {exc}") from None
        if session.face_region not in ("lower", "upper", "full"):
            raise SessionError(f"{path}: field face_region: {session.face_region!r} is not 'lower', 'upper' or 'full'")
        if session.split is not None and session.split not in SPLITS:
            raise SessionError(f"{path}: field split: {session.split!r} is not one of {', '.join(SPLITS)}")
        for name, value in (("solver", session.solver), ("audio.file", session.audio.file)):
            if not isinstance(value, str) or not value or "/" in value or "\\" in value or value in (".", ".."):
                raise SessionError(f"{path}: field {name}: {value!r} must name a file inside the take folder")
        if not session.fps or session.fps <= 0:
            raise SessionError(f"{path}: field fps: must be positive")
        return session
