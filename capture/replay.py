"""Recorded-fixture replay: a fixture take through depthai's replay nodes and the shared checker, to a session folder."""

from __future__ import annotations

import shutil
from pathlib import Path

from . import rig
from .session import Counts, Session, SessionError

COPIED = ("audio.wav", "audio_clock.csv", "solver.csv", "truth.json")


def replay_take(fixture: Path, out: Path) -> Session:
    """Replay `fixture` (a session folder with RGB-D recordings) into the empty folder `out`."""
    session = Session.read(fixture)
    for name in ("audio.wav", session.solver):
        if not (fixture / name).is_file():
            raise SessionError(f"{fixture / name}: missing from the fixture")
    if session.video:
        for key in ("rgb", "rgb_meta", "depth"):
            if not (fixture / session.video.get(key, "")).is_file():
                raise SessionError(f"{fixture}/session.json: field video.{key}: file missing")
        stats = rig.replay(fixture, out, session.fps, expected=session.counts.frames)
        rgb, depth = stats["rgb"], stats["depth"]
        if rgb.frames != depth.frames:
            raise SessionError(f"{fixture}: replay gave {rgb.frames} RGB but {depth.frames} depth frames")
        first = rgb.first_seq or 0
        session.counts = Counts(frames=rgb.frames, dropped_frames=rgb.dropped + first, audio_xruns=session.counts.audio_xruns)
        session.capture_start = round(rgb.first_ts, 6)
        session.capture_end = round(rgb.last_ts + 1 / session.fps, 6)
    for name in COPIED:
        if (fixture / name).is_file():
            shutil.copy2(fixture / name, out / name)
    session.camera = {"model": f"replay:{fixture.name}", "serial": "", "fixture": str(fixture)}
    session.source = "replay"
    session.write(out)
    return session
