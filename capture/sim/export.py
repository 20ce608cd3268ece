"""Writes a simulated take as a session folder: session.json, audio.wav, solver.csv, audio clock, truth.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import channels as C
from .. import solver_csv, wav
from ..session import AudioInfo, Counts, Session
from .performer import AUDIO_RATE, Take

AUDIO_CLOCK = "audio_clock.csv"


def record_video(take: Take, folder: Path) -> dict[str, str]:
    """Render the face of every delivered camera frame and record RGB-D through depthai into `folder`."""
    from .. import rig
    from .render import render_depth, render_rgb

    def frames():
        for seq, ts in zip(take.frame_seq, take.frame_time):
            yield int(seq), float(ts), render_rgb(take.clean[seq], take.head[seq]), render_depth(take.clean[seq], take.head[seq])

    stats = rig.record_frames(folder, frames(), len(take.frame_seq), take.fps)
    for name, st in stats.items():
        if st.frames != len(take.frame_seq):
            raise RuntimeError(f"depthai recorded {st.frames} of {len(take.frame_seq)} {name} frames")
    return {"rgb": rig.RGB_VIDEO, "rgb_meta": rig.RGB_META, "depth": rig.DEPTH_FILE}


def write_take(take: Take, folder: Path, camera: dict | None = None, source: str = "simulate",
               video: bool = False) -> Session:
    """Write every file of the take into `folder` (which must exist) and return its session record."""
    recorded = C.recorded_names(take.face_region)
    cols = [C.index_of(n) for n in recorded]
    wav.write(folder / "audio.wav", take.audio, AUDIO_RATE)
    stamps = take.frame_time[np.searchsorted(take.frame_seq, take.solver_rows)]
    solver_csv.write(folder / "solver.csv", stamps, take.solver_rows, take.tracking, take.solver_head,
                     take.solver_values[:, cols], recorded)
    with open(folder / AUDIO_CLOCK, "w", encoding="utf-8") as fh:
        fh.write("sample,time\n")
        fh.writelines(f"{int(s)},{t:.6f}\n" for s, t in take.audio_timestamps)
    n_cam = len(take.clean)
    session = Session(
        take_id=take.take_id, subset=take.subset, actor_id=take.actor_id, script=take.text,
        face_region=take.face_region, fps=take.fps,
        camera=camera or {"model": "sim:performer", "serial": ""},
        audio=AudioInfo("audio.wav", AUDIO_RATE, 1, round(take.audio_first_sample_reported, 6), 0),
        capture_start=round(float(take.frame_time[0]), 6),
        capture_end=round(float(take.frame_time[-1] + 1 / take.fps), 6),
        counts=Counts(frames=int(len(take.frame_seq)), dropped_frames=int(n_cam - len(take.frame_seq)), audio_xruns=0),
        source=source,
        video=record_video(take, folder) if video else {},
    )
    session.write(folder)
    (folder / "truth.json").write_text(json.dumps(take.truth, indent=2) + "\n", encoding="utf-8")
    return session
