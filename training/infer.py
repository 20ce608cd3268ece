"""Inference from audio alone: offline (whole file) and streaming (chunks in, frames out), with exporters."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from capture.rigs import Rig, builtin, mapping
from dataset.features import FeatureParams, mfcc, pad_for_windows
from dataset.sync import SAMPLE_RATE, SAMPLES_PER_FRAME

from . import checkpoint as ckpt
from .models.nets import build


@dataclass
class Animator:
    """A trained network with its feature normalisation, feature params and rig, as training saw them."""

    net: torch.nn.Module
    mean: torch.Tensor
    std: torch.Tensor
    params: FeatureParams
    kind: str
    rig: Rig

    @classmethod
    def load(cls, path: Path) -> "Animator":
        """From a best.pt / last.pt checkpoint (weights only)."""
        state = ckpt.load(path)
        if "rig" not in state or "features" not in state:
            raise ckpt.CheckpointError(f"{path}: no rig or feature params recorded (trained by an older a2f); retrain it")
        rig = Rig.from_dict(state["rig"], str(path))
        params = FeatureParams(**state["features"])
        cfg = state["config"]
        net = build(state["kind"], int(state["feat_mean"].shape[0]), int(cfg["hidden"]), rig.width, float(cfg.get("dropout", 0.0)),
                    params.window_frames, float(cfg.get("attention_std", 4.0)), int(state.get("members", 1)))
        net.load_state_dict(state["model"])
        net.eval()
        return cls(net, state["feat_mean"], state["feat_std"], params, state["kind"], rig)

    def frames_from_features(self, feats: np.ndarray, batch: int = 512) -> np.ndarray:
        """(n, channels) values 0-100 for per-frame features (n, dim), windows edge-padded."""
        padded = torch.from_numpy(pad_for_windows(feats, self.params.window_frames))
        windows = padded.unfold(0, self.params.window_frames, 1).transpose(1, 2)
        out = []
        with torch.no_grad():
            for lo in range(0, len(windows), batch):
                out.append(self.net((windows[lo:lo + batch] - self.mean) / self.std))
        return (torch.cat(out).clamp(0, 1) * 100).numpy() if out else np.zeros((0, self.rig.width), np.float32)


def load_audio_44k(path: Path) -> np.ndarray:
    """Any readable audio file as 44.1 kHz mono, padded to whole video frames."""
    import soxr

    from dataset.audio import read_mono

    audio, rate = read_mono(path)
    if rate != SAMPLE_RATE:
        audio = soxr.resample(audio, rate, SAMPLE_RATE, quality="HQ")
    n = int(np.ceil(len(audio) / SAMPLES_PER_FRAME))
    return np.pad(audio, (0, n * SAMPLES_PER_FRAME - len(audio))).astype(np.float32)


def infer_offline(animator: Animator, audio: np.ndarray) -> np.ndarray:
    """(frames, channels) on 0-100 at 30 FPS for a whole 44.1 kHz recording."""
    k = len(audio) // SAMPLES_PER_FRAME
    return animator.frames_from_features(mfcc(audio, k, animator.params))


class Streamer:
    """Chunks of 44.1 kHz audio in, frames out once their window's future (about 1.07 s) has arrived.

    Features are recomputed over a sliding buffer of recent audio, so every emitted frame sees the
    same 64-frame window an offline pass would (edges excepted); `lookahead_frames` is the latency.
    """

    def __init__(self, animator: Animator) -> None:
        self.a = animator
        p = animator.params
        self.half = p.window_frames // 2
        self.future = p.window_frames - self.half - 1 + p.delta_width // 2 + 1  # window + delta support + 1 frame
        self.audio = np.zeros(0, np.float32)
        self.first = 0  # absolute frame index of self.audio[0]
        self.emitted = 0
        self.compute_s: list[float] = []

    @property
    def lookahead_frames(self) -> int:
        """Frames of audio needed after a frame before it can be emitted."""
        return self.future

    def push(self, chunk: np.ndarray, final: bool = False) -> np.ndarray:
        """Add audio; returns the frames (n, channels) that became complete."""
        self.audio = np.concatenate([self.audio, np.asarray(chunk, np.float32)])
        have = self.first + len(self.audio) // SAMPLES_PER_FRAME
        last = have if final else have - self.future
        if last <= self.emitted:
            return np.zeros((0, self.a.rig.width), np.float32)
        t0 = time.perf_counter()
        k = len(self.audio) // SAMPLES_PER_FRAME
        feats = mfcc(self.audio[: k * SAMPLES_PER_FRAME], k, self.a.params)
        lo = self.emitted - self.first
        hi = last - self.first
        rows = []
        for j in range(lo, hi):
            idx = np.clip(np.arange(j - self.half, j - self.half + self.a.params.window_frames), 0, k - 1)
            rows.append(feats[idx])
        with torch.no_grad():
            x = (torch.from_numpy(np.stack(rows)) - self.a.mean) / self.a.std
            out = (self.a.net(x).clamp(0, 1) * 100).numpy()
        self.compute_s.append((time.perf_counter() - t0) / max(len(rows), 1))
        self.emitted = last
        # keep the audio that the next windows and their deltas still need, and a little more
        keep = self.emitted - self.half - self.a.params.delta_width - 2
        if keep > self.first:
            self.audio = self.audio[(keep - self.first) * SAMPLES_PER_FRAME:]
            self.first = keep
        return out


def write_faceshift(path: Path, values: np.ndarray, rig: Rig, fps: float = 30.0) -> None:
    """Faceshift-style CSV (timestamp, frame, tracking, head pose, then the rig's names, 0-100), importable by add-take."""
    from capture import solver_csv

    n = len(values)
    solver_csv.write(path, np.arange(n) / fps, np.arange(n), np.ones(n, np.int8), np.zeros((n, 6), np.float32),
                     values.astype(np.float32), list(rig.channels))


def write_matrix_csv(path: Path, values: np.ndarray, rig: Rig) -> None:
    """The rig's names as header, one row per 30 FPS frame, on the rig's own scale (the matrix export family)."""
    scaled = values * (rig.scale / 100.0)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(rig.channels) + "\n")
        for row in scaled:
            fh.write(",".join(f"{v:.6g}" for v in row) + "\n")


LIVELINK_ANGLES = ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw",
                   "RightEyePitch", "RightEyeRoll"]


def write_livelink(path: Path, values: np.ndarray, rig: Rig, fps_in: float = 30.0, fps_out: float = 60.0) -> None:
    """Live Link Face CSV in the app's own column order: Timecode, BlendshapeCount, the 52 ARKit names (0-1), 9 angles, 60 FPS.

    Channels of `rig` are placed by name (or alias) onto ARKit's 52; those it lacks are written as 0.
    """
    arkit = builtin("arkit52")
    pairs = mapping(rig, arkit)
    if not pairs:
        raise ValueError(f"rig {rig.name} shares no channel with ARKit's 52: use --format csv or json")
    t_in = np.arange(len(values)) / fps_in
    t_out = np.arange(0, t_in[-1] + 1e-9, 1 / fps_out) if len(values) else np.zeros(0)
    up = np.zeros((len(t_out), arkit.width))
    for i, j in pairs:
        up[:, j] = np.interp(t_out, t_in, values[:, i]) / 100
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(["Timecode", "BlendshapeCount", *arkit.channels, *LIVELINK_ANGLES]) + "\n")
        for i, t in enumerate(t_out):
            h, rem = divmod(t, 3600)
            m, s = divmod(rem, 60)
            sec = int(s)
            frame = (s - sec) * fps_out
            code = f"{int(h):02d}:{int(m):02d}:{sec:02d}:{frame:06.3f}"
            fh.write(code + f",{arkit.width + len(LIVELINK_ANGLES)}," + ",".join(f"{v:.10f}" for v in up[i])
                     + ",0" * len(LIVELINK_ANGLES) + "\n")


def write_json(path: Path, values: np.ndarray, rig: Rig, fps: float = 30.0) -> None:
    """{"fps", "rig", "scale", "channels", "frames": [[values 0-100], ...]}."""
    path.write_text(json.dumps({"fps": fps, "rig": rig.name, "scale": "0-100", "channels": list(rig.channels),
                                "frames": np.round(values, 3).tolist()}) + "\n", encoding="utf-8")


WRITERS = {"faceshift": write_faceshift, "livelink": write_livelink, "csv": write_matrix_csv, "json": write_json}


def cmd_infer(args) -> int:
    """`a2f infer AUDIO --checkpoint CKPT -o OUT [--format faceshift|livelink|json] [--stream]`."""
    from dag import durable
    from dag.errors import UserError
    from dataset.audio import AudioError

    from .checkpoint import CheckpointError

    try:
        animator = Animator.load(Path(args.checkpoint))
        audio = load_audio_44k(Path(args.audio))
    except (CheckpointError, AudioError) as exc:
        raise UserError(str(exc), code=2) from None
    t0 = time.perf_counter()
    if args.stream:
        s = Streamer(animator)
        chunk = int(args.chunk_ms / 1000 * SAMPLE_RATE)
        parts = [s.push(audio[i:i + chunk], final=i + chunk >= len(audio)) for i in range(0, len(audio), chunk)]
        values = np.concatenate([p for p in parts if len(p)]) if parts else np.zeros((0, animator.rig.width))
        print(f"streamed {len(values)} frames in {args.chunk_ms:.0f} ms chunks; lookahead {s.lookahead_frames} frames "
              f"({s.lookahead_frames / 30:.3f} s); compute {1000 * float(np.mean(s.compute_s)):.3f} ms per frame")
    else:
        values = infer_offline(animator, audio)
        dt = time.perf_counter() - t0
        print(f"{len(values)} frames in {dt:.2f} s ({1000 * dt / max(len(values), 1):.3f} ms per frame)")
    out = Path(args.o)
    try:
        with durable.replacing(out) as tmp:
            WRITERS[args.format](tmp, values, animator.rig)
    except ValueError as exc:
        raise UserError(str(exc), code=2) from None
    print(f"wrote {out} ({args.format})")
    return 0
