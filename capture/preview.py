"""`a2f preview`: a take as a video: RGB, colour-mapped depth and blendshape curves side by side, audio muxed."""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from dag.escape import video_text

from . import rig, wav
from .session import Session, SessionError

CURVES = ("JawOpen", "LipsTogether", "LipsPucker", "MouthSmile_L", "EyeBlink_L", "BrowsU_C")
COLOURS = ((80, 200, 255), (255, 160, 80), (120, 255, 120), (200, 120, 255), (255, 255, 120), (160, 160, 255))
H, W_PANEL = 240, 320


def curves_panel(table: pd.DataFrame, t: float, names: list[str], window_s: float = 4.0) -> np.ndarray:
    """A 320x240 plot of the curves over the `window_s` seconds around time `t` (capture clock)."""
    img = np.full((H, W_PANEL, 3), 25, np.uint8)
    lo, hi = t - window_s / 2, t + window_s / 2
    part = table[(table["timestamp"] >= lo) & (table["timestamp"] <= hi)]
    cv2.line(img, (W_PANEL // 2, 0), (W_PANEL // 2, H), (90, 90, 90), 1)
    for k, (name, colour) in enumerate(zip(names, COLOURS)):
        cv2.putText(img, video_text(name), (4, 14 + 13 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.38, colour, 1, cv2.LINE_AA)
        if len(part) < 2:
            continue
        x = ((part["timestamp"].to_numpy() - lo) / window_s * (W_PANEL - 1)).astype(np.int32)
        y = (H - 4 - part[name].to_numpy() / 100 * (H - 90)).astype(np.int32)
        cv2.polylines(img, [np.stack([x, y], axis=1)], False, colour, 1, cv2.LINE_AA)
    return img


def _audio_from(folder: Path, session: Session, start: float, seconds: float, out: Path) -> None:
    """The take's audio from capture time `start`, as placed by session.json's stamp, written as 16-bit WAV."""
    span = max(session.capture_end - session.audio.first_sample_time, 0.0)
    # mono from the start, and no longer than the take allows (import's default tolerance: 5 s or 10 %)
    mono, rate = wav.read_mono(folder / session.audio.file, max_seconds=span + max(5.0, 0.1 * span))
    skip = int(round((start - session.audio.first_sample_time) * rate))
    n = int(seconds * rate)
    clip = np.zeros(n, np.float32)
    src = mono[max(skip, 0): max(skip, 0) + n - max(-skip, 0)]
    clip[max(-skip, 0): max(-skip, 0) + len(src)] = src
    wav.write(out, np.clip(clip * 32768, -32768, 32767).astype(np.int16), rate)


def render_preview(folder: Path, out: Path) -> int:
    """Write the preview video of a take folder; returns the number of frames."""
    import imageio_ffmpeg

    session = Session.read(folder)
    if not session.video:
        raise SessionError(f"{folder}/session.json: field video: the take has no RGB-D recording to preview")
    table = pd.read_csv(folder / session.solver)
    names = [n for n in CURVES if n in table.columns]
    rgb, depth = rig.read_frames(folder, session.fps)
    depth_by_seq = {seq: d for seq, _, d in depth}
    first_t = rgb[0][1]
    seconds = rgb[-1][1] - first_t + 1 / session.fps
    with tempfile.TemporaryDirectory() as tmp:
        audio_path = Path(tmp) / "audio.wav"
        _audio_from(folder, session, first_t, seconds, audio_path)
        size = (W_PANEL * 3, H)
        writer = imageio_ffmpeg.write_frames(str(out), size, fps=session.fps, audio_path=str(audio_path),
                                             audio_codec="aac", macro_block_size=8, quality=7)
        writer.send(None)
        count = 0
        k = 0
        n_frames = int(round(seconds * session.fps))
        for i in range(n_frames):  # one output frame per nominal frame slot; a dropped frame repeats the last
            t = first_t + i / session.fps
            while k + 1 < len(rgb) and rgb[k + 1][1] <= t + 0.5 / session.fps:
                k += 1
            seq, ts, colour = rgb[k]
            d = depth_by_seq.get(seq)
            dimg = np.zeros((H, W_PANEL, 3), np.uint8) if d is None else cv2.resize(
                cv2.applyColorMap(cv2.convertScaleAbs(d, alpha=255 / 800), cv2.COLORMAP_TURBO), (W_PANEL, H),
                interpolation=cv2.INTER_NEAREST)
            frame = np.concatenate([cv2.resize(colour, (W_PANEL, H)), dimg, curves_panel(table, ts, names)], axis=1)
            cv2.putText(frame, video_text(f"{session.subset}/{session.take_id} seq {seq}"), (4, H - 6), cv2.FONT_HERSHEY_SIMPLEX,
                        0.4, (255, 255, 255), 1, cv2.LINE_AA)
            writer.send(np.ascontiguousarray(frame[:, :, ::-1]))
            count += 1
        writer.close()
    return count
