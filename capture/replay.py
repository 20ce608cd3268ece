"""Recorded-fixture replay and crash recovery: takes through depthai's nodes and the shared checker."""

from __future__ import annotations

import shutil
from pathlib import Path

from . import journal as J
from . import rig, wav
from .session import Counts, Session, SessionError

COPIED = ("audio.wav", "audio_clock.csv", "solver.csv", "truth.json")


def replay_take(fixture: Path, out: Path, crash_safe: bool = False, speed: float | None = None,
                fixture_ref: str | None = None, labels: dict[str, str] | None = None) -> Session:
    """Replay `fixture` (a session folder, RGB-D or audio-only) into the empty folder `out`.

    With `crash_safe`, session.json is written first in state 'recording' and every frame is journalled,
    so a killed replay can be finished by `recover_take`, as a killed live capture can. `fixture_ref` is how
    session.json names the fixture (a workspace-relative path; the folder's name by default).
    """
    session = Session.read(fixture)
    for key, value in (labels or {}).items():  # subset, actor_id, take_id, face_region given at capture time
        setattr(session, key, value)
    for name in ("audio.wav", session.solver):
        if not (fixture / name).is_file():
            raise SessionError(f"{fixture / name}: missing from the fixture")
    if session.video:
        for key in ("rgb", "rgb_meta", "depth"):
            if not (fixture / session.video.get(key, "")).is_file():
                raise SessionError(f"{fixture}/session.json: field video.{key}: file missing")
    for name in COPIED:
        if (fixture / name).is_file():
            shutil.copy2(fixture / name, out / name)
    session.camera = {"model": f"replay:{fixture.name}", "serial": "", "fixture": fixture_ref or fixture.name}
    session.source = "replay"
    if session.video:
        journal = J.Journal(out) if crash_safe else None
        if crash_safe:
            session.state = "recording"
            session.write(out)
        old_speed = rig.REPLAY_SPEED
        try:
            if speed:
                rig.REPLAY_SPEED = speed
            stats = rig.replay(fixture, out, session.fps, expected=session.counts.frames, journal=journal)
        finally:
            rig.REPLAY_SPEED = old_speed
        rgb, depth = stats["rgb"], stats["depth"]
        if rgb.frames != depth.frames:
            raise SessionError(f"{fixture}: replay gave {rgb.frames} RGB but {depth.frames} depth frames")
        _finalise(session, rgb, session.counts.audio_xruns)
        if journal is not None:
            journal.discard()
    session.state = "complete"
    session.write(out)
    return session


def _finalise(session: Session, rgb: rig.StreamStats, xruns: int) -> None:
    first = rgb.first_seq or 0
    session.counts = Counts(frames=rgb.frames, dropped_frames=rgb.dropped + first, audio_xruns=xruns)
    session.capture_start = round(rgb.first_ts, 6)
    session.capture_end = round(rgb.last_ts + 1 / session.fps, 6)


def recording_session(folder: Path) -> Session:
    """A killed capture's session, refused in one line unless it is still recording and its audio can be repaired
    (checked before anything in the take is changed)."""
    session = Session.read(folder)
    if session.state != "recording":
        raise SessionError(f"{folder}/session.json: field state: '{session.state}': nothing to recover")
    audio = folder / session.audio.file
    if audio.is_file():
        wav.check_repairable(audio)
    return session


def recover_take(folder: Path) -> Session:
    """Finish a take whose capture was killed: rebuild its recordings from the journal, set counts and end time."""
    session = recording_session(folder)
    audio = folder / session.audio.file
    rgb = {seq: (ts, f) for seq, ts, f in J.read(folder, "rgb")}
    depth = {seq: (ts, f) for seq, ts, f in J.read(folder, "depth")}
    if not rgb:
        raise SessionError(f"{folder}/{J.JOURNAL_DIR}: no whole RGB frame was journalled; the take holds no video")
    for name in (rig.RGB_VIDEO, rig.RGB_META, rig.DEPTH_FILE):
        (folder / name).unlink(missing_ok=True)  # the recorders' buffered files are incomplete
    # every whole journalled frame of each stream is kept: each loses at most its torn last record
    frames = ((s, (rgb.get(s) or depth[s])[0], rgb.get(s, (0, None))[1], depth.get(s, (0, None))[1])
              for s in sorted(set(rgb) | set(depth)))
    stats = rig.record_frames(folder, frames, None, session.fps)
    if audio.is_file():
        wav.repair(audio)  # a live recorder's header sizes are patched only at the end
    _finalise(session, stats["rgb"], session.counts.audio_xruns)
    session.state = "recovered"
    session.video = {"rgb": rig.RGB_VIDEO, "rgb_meta": rig.RGB_META, "depth": rig.DEPTH_FILE}
    session.write(folder)
    J.Journal(folder).discard()
    return session
