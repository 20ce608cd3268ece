"""A real held-out take on any rig, truth beside the best model: bars of the channels that move, a scrolling trace, audio.

The face renderer draws Faceshift's 51 only; a studio's own rig (FACEGOOD's 116 controls, a Maya rig)
gets this instead: the same frames side by side, so a person sees whether the mouth opens when it should.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from dag.escape import video_text

from .tables import label

BARS = 8  # channels shown: those whose truth moves most on the take
W, H = 960, 360
TRACE_S = 4.0  # seconds of the most active channel shown scrolling under the bars


def _panel(values: np.ndarray, names: list[str], title: str) -> np.ndarray:
    import cv2

    img = np.full((H - 110, W // 2, 3), 24, np.uint8)
    cv2.putText(img, video_text(title), (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    for i, (v, name) in enumerate(zip(values, names)):
        y = 40 + i * 25
        cv2.putText(img, video_text(name)[:24], (10, y + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (200, 200, 200), 1, cv2.LINE_AA)
        cv2.rectangle(img, (210, y), (210 + int(250 * float(np.clip(v, 0, 1))), y + 16), (255, 170, 60), -1)
    return img


def _trace(truth: np.ndarray, pred: np.ndarray, k: int, name: str) -> np.ndarray:
    import cv2

    img = np.full((110, W, 3), 12, np.uint8)
    span = int(TRACE_S * 30)
    lo = max(0, k - span // 2)
    seg_t, seg_p = truth[lo:lo + span], pred[lo:lo + span]
    top = max(float(truth.max()), 1e-6)
    for seg, colour in ((seg_t, (255, 255, 255)), (seg_p, (255, 170, 60))):
        pts = np.stack([np.arange(len(seg)) * (W - 20) / max(span - 1, 1) + 10, 100 - 85 * seg / top], axis=1).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, colour, 1, cv2.LINE_AA)
    x = int((k - lo) * (W - 20) / max(span - 1, 1) + 10)
    cv2.line(img, (x, 5), (x, 105), (90, 90, 90), 1)
    cv2.putText(img, video_text(f"{name}: truth (white), model (blue)"), (10, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.42,
                (200, 200, 200), 1, cv2.LINE_AA)
    return img


def preview_real(kept: dict, report: dict, aligned: Path, out: Path, seconds: float = 20.0) -> Path | None:
    """reports/preview_real.mp4 for the first real-speech set not on Faceshift's rig; None when there is none."""
    import imageio_ffmpeg

    from dataset.audio import read_mono, write_pcm16

    real = report.get("real") or {}
    subset = next((s for s in sorted(kept) if kept[s]["rig"].name != "faceshift51" and any(s in r for r in real.values())), None)
    if subset is None:
        return None
    info = kept[subset]
    best = min((k for k in info["preds"] if subset in real.get(k, {}) and k != "mean_pose"),
               key=lambda k: real[k][subset], default=None)
    if best is None:
        return None
    take = info["take"]
    truth, pred = take.targets / 100.0, np.clip(info["preds"][best], 0, 1)
    order = np.argsort(-truth[take.valid].std(axis=0), kind="stable")[:BARS]
    names = [info["rig"].channels[j] for j in order]
    n = min(len(take.valid), int(seconds * 30))
    audio, rate = read_mono(aligned / take.take / "audio.wav")
    path = out / "preview_real.mp4"
    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "a.wav"
        write_pcm16(wav, audio[: n * 1470], rate)
        writer = imageio_ffmpeg.write_frames(str(path), (W, H), fps=30, audio_path=str(wav), audio_codec="aac",
                                             macro_block_size=8, quality=7)
        writer.send(None)
        for k in range(n):
            top = np.concatenate([_panel(truth[k, order], names, f"truth: {take.take}"),
                                  _panel(pred[k, order], names, label(best))], axis=1)
            frame = np.concatenate([top, _trace(truth[:n, order[0]], pred[:n, order[0]], k, names[0])], axis=0)
            writer.send(np.ascontiguousarray(frame[:, :, ::-1]))
        writer.close()
    return path
