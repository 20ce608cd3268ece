"""Inference from audio alone: offline (whole file) and streaming (chunks in, frames out), with exporters."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from capture.rigs import Rig, builtin, mapping
from dag.escape import csv_line
from dataset.features.mfcc import FeatureParams, cepstra, framed_mel_power, pad_for_windows, window_reach, with_deltas
from dataset.rates import SAMPLE_RATE, SAMPLES_PER_FRAME

from . import checkpoint as ckpt
from .models.nets import build


BF16_CPU_NEEDS = "AVX-512 (avx512bw, avx512vl, avx512dq; native bf16 with avx512_bf16 or amx_bf16)"


@lru_cache(maxsize=None)
def bf16_unsupported(device_type: str = "cpu") -> str | None:
    """Why bfloat16 autocast cannot run an LSTM on this kind of device, or None when it can (one tiny probe, cached)."""
    if device_type == "cuda":
        return None if torch.cuda.is_bf16_supported() else f"{torch.cuda.get_device_name(0)} has no bf16"
    lstm = torch.nn.LSTM(4, 4, batch_first=True, bidirectional=True)
    try:
        with torch.no_grad(), torch.autocast(device_type, dtype=torch.bfloat16):
            lstm(torch.zeros(1, 2, 4))
    except RuntimeError:  # oneDNN: "could not create a primitive descriptor for the LSTM forward propagation primitive"
        cap = torch.backends.cpu.get_cpu_capability() if device_type == "cpu" else device_type
        return f"this CPU ({cap}) cannot run a bf16 LSTM: oneDNN needs {BF16_CPU_NEEDS}"
    return None


class PrecisionError(ValueError):
    """A precision this device cannot run."""


@dataclass
class Animator:
    """A trained network with its feature normalisation, feature params, rig and window, as training saw them."""

    net: torch.nn.Module
    mean: torch.Tensor
    std: torch.Tensor
    params: FeatureParams
    kind: str
    rig: Rig
    precision: str = "fp32"  # "bf16": the network under bfloat16 autocast (features stay float32/float64)
    future: int | None = None  # frames of its window after the frame (the profile's window_future; None: centred)
    truth_std: np.ndarray | None = None  # the training truth's spread per channel (0-1), None in older checkpoints
    motion: float = 0.0  # the `motion` setting: a whole take's prediction is restored to this times truth_std

    @property
    def restores(self) -> bool:
        """Whether the network was trained with the spread restoration (`motion` on, and its spread recorded)."""
        return self.motion > 0 and self.truth_std is not None

    def finish(self, values: np.ndarray) -> np.ndarray:
        """A whole take's (frames, channels) prediction on the 0-1 scale after the spread restoration that the
        network was trained with (`motion`, training/gain.py); unchanged when it has none."""
        if not self.restores:
            return values
        from .gain import restore_spread

        return restore_spread(values, self.truth_std, self.motion)

    def run(self, x: torch.Tensor) -> torch.Tensor:
        """The network on normalised windows, in this animator's precision, as float32 on the 0-1 scale."""
        with torch.no_grad():
            if self.precision == "bf16":
                why = bf16_unsupported(x.device.type)
                if why:
                    raise PrecisionError(f"precision bf16: {why}")
                with torch.autocast(x.device.type, dtype=torch.bfloat16):
                    return self.net(x).float()
            return self.net(x)

    def use_precision(self, precision: str, device_type: str = "cpu") -> str | None:
        """Run in `precision` ("fp32" or "bf16"); bf16 where the device cannot run it falls back to fp32, and the
        one line saying so is returned (None when the precision is the one asked for)."""
        why = bf16_unsupported(device_type) if precision == "bf16" else None
        self.precision = "fp32" if why else precision
        return f"--precision bf16: {why}; running fp32 instead" if why else None

    @classmethod
    def load(cls, path: Path) -> "Animator":
        """From a best.pt / last.pt checkpoint (weights only)."""
        state = ckpt.load(path)
        if "rig" not in state or "features" not in state:
            raise ckpt.CheckpointError(f"{path}: no rig or feature params recorded (trained by an older a2f); retrain it")
        rig = Rig.from_dict(state["rig"], str(path))
        features = dict(state["features"])
        future = features.pop("window_future", None)  # recorded beside window_frames when the profile set it
        params = FeatureParams(**features)
        cfg = state["config"]
        net = build(state["kind"], int(state["feat_mean"].shape[0]), int(cfg["hidden"]), rig.width, float(cfg.get("dropout", 0.0)),
                    params.window_frames, float(cfg.get("attention_std", 4.0)), int(state.get("members", 1)), future=future)
        net.load_state_dict(state["model"])
        net.eval()
        spread = state.get("truth_std")
        return cls(net, state["feat_mean"], state["feat_std"], params, state["kind"], rig, future=future,
                   truth_std=None if spread is None else spread.numpy().astype(np.float64),
                   motion=float(cfg.get("motion", 0.0)))

    def frames_from_features(self, feats: np.ndarray, batch: int = 64) -> np.ndarray:
        """(n, channels) values 0-100 for per-frame features (n, dim), windows edge-padded."""
        padded = torch.from_numpy(pad_for_windows(feats, self.params.window_frames, self.future))
        windows = padded.unfold(0, self.params.window_frames, 1).transpose(1, 2)
        out = []  # batches of 64: the fastest shape on a 2-core CPU (bench/inference.py)
        for lo in range(0, len(windows), batch):
            out.append(self.run((windows[lo:lo + batch] - self.mean) / self.std))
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
    """(frames, channels) on 0-100 at 30 FPS for a whole 44.1 kHz recording (MFCC or LPC, as the model's kind reads),
    after the spread restoration the network was trained with (Animator.finish)."""
    from .inputs import from_audio

    k = len(audio) // SAMPLES_PER_FRAME
    values = animator.frames_from_features(from_audio(animator.kind, audio, k, animator.params))
    if not animator.restores:
        return values  # bit for bit what streaming gives
    return (animator.finish(values / 100.0) * 100.0).astype(values.dtype)


def analysis_reach(p: FeatureParams) -> int:
    """Samples after a frame's start that its analysis window weighs: the window (win_length, centred in n_fft)
    spans [start - n_fft / 2 + pad, that + win_length), so 1470 of the n_fft / 2 = 2048 its spectrum's frame reads."""
    return min(p.n_fft // 2, (p.n_fft - p.win_length) // 2 + p.win_length - p.n_fft // 2)


class Streamer:
    """Chunks of 44.1 kHz audio in, frames out once their window's future has arrived (about 1.2 s for the paper's
    centred window; 33 ms for one with window_future 0 and no deltas).

    Features are computed incrementally: each frame's cepstra once, as soon as the audio its analysis window weighs
    is in; its deltas once its neighbours' cepstra are; every emitted frame sees the window an offline pass would
    (the take's two ends included), so streaming equals `infer_offline`. `lookahead_frames` is the latency.
    """

    def __init__(self, animator: Animator) -> None:
        from .inputs import source

        p = animator.params
        if source(animator.kind).column != "mfcc":
            raise ValueError(f"streaming computes MFCC features; a {animator.kind} model reads {source(animator.kind).column}: "
                             f"run it offline (without --stream)")
        if p.top_db is not None:
            raise ValueError("streaming needs features.top_db: null (clipping depends on the whole take's loudest frame)")
        self.a = animator
        self.past, self.ahead = window_reach(p.window_frames, animator.future)  # window frames before, after the emitted one
        self.edge = p.delta_width // 2 if p.deltas else 0  # cepstra needed after a frame before its deltas are final
        self.reach = p.n_fft // 2  # audio samples after a frame's start that its spectrum's frame spans
        self.needs = analysis_reach(p)  # of them, those its analysis window weighs (the rest count 0 times)
        self.future = self.ahead + self.edge - 1 + -(-self.needs // SAMPLES_PER_FRAME)  # 35 by default
        self.s0 = -self.reach  # absolute sample index of self.audio[0] (the zeros before the take count)
        self.audio = np.zeros(self.reach, np.float32)
        self.ceps = np.zeros((0, p.n_mfcc))  # cepstra of frames [c0, c0 + len)
        self.c0 = 0
        self.feats = np.zeros((0, p.dim), np.float32)  # features of frames [f0, f0 + len)
        self.f0 = 0
        self.emitted = 0
        self.spectra = 0  # frames whose spectrum was computed: each once
        self.compute_s: list[float] = []

    @property
    def lookahead_frames(self) -> int:
        """Frames of audio needed after a frame before it can be emitted."""
        return self.future

    def push(self, chunk: np.ndarray, final: bool = False, limit: int | None = None) -> np.ndarray:
        """Add audio; returns the frames (n, channels) that became complete (at most `limit`: the rest come with the
        next push, which may be empty)."""
        t0 = time.perf_counter()
        self.audio = np.concatenate([self.audio, np.asarray(chunk, np.float32)])
        end = self.s0 + len(self.audio)  # absolute samples received
        total = end // SAMPLES_PER_FRAME if final else None  # frames of the take, once it has ended
        self._add_cepstra(total if final else (end - self.needs) // SAMPLES_PER_FRAME + 1)
        self._add_features(total)
        ready = self.f0 + len(self.feats)
        last = ready if final else ready - self.ahead
        last = last if limit is None else min(last, self.emitted + limit)
        if last <= self.emitted:
            return np.zeros((0, self.a.rig.width), np.float32)
        out = self._frames(self.emitted, last, total)
        self.compute_s.append((time.perf_counter() - t0) / (last - self.emitted))
        self.emitted = last
        self._trim()
        return out

    def _add_cepstra(self, upto: int) -> None:
        """Cepstra of frames up to `upto` whose analysis windows' audio has arrived (zeros after the take's end, and
        for the samples the window weighs 0 that have not arrived: the spectrum offline's, bit for bit)."""
        p = self.a.params
        k0 = self.c0 + len(self.ceps)
        n = upto - k0
        if n <= 0:
            return
        lo = k0 * SAMPLES_PER_FRAME - self.reach - self.s0  # frame k0's first sample in self.audio
        seg = self.audio[lo:]
        need = (n - 1) * SAMPLES_PER_FRAME + p.n_fft
        if len(seg) < need:  # at the take's end (librosa's centred frames read zeros) or past the analysis window
            seg = np.concatenate([seg, np.zeros(need - len(seg), np.float32)])
        self.ceps = np.concatenate([self.ceps, cepstra(framed_mel_power(seg, n, p), p)])
        self.spectra += n

    def _add_features(self, total: int | None) -> None:
        """Features (cepstra and deltas) of the frames whose deltas' neighbours are all in; the first and last
        frames' deltas are fitted on the take's first and last delta_width frames, as offline."""
        p = self.a.params
        k = self.f0 + len(self.feats)
        have = self.c0 + len(self.ceps)
        if total is None:
            upto, stop = have - self.edge, have
            if k < self.edge and have < p.delta_width:
                return
        else:
            upto = stop = have
        if upto <= k:
            return
        lo = max(self.c0, k - self.edge)
        if total is not None:
            lo = max(self.c0, min(lo, have - p.delta_width))
        part = with_deltas(self.ceps[lo - self.c0: stop - self.c0], p)
        self.feats = np.concatenate([self.feats, part[k - lo: upto - lo].astype(np.float32)])

    def _frames(self, lo: int, hi: int, total: int | None) -> np.ndarray:
        """Network output for frames [lo, hi): each window's rows, edge frames repeated as offline."""
        p = self.a.params
        last = (total if total is not None else self.f0 + len(self.feats)) - 1
        rows = [self.feats[np.clip(np.arange(j - self.past, j - self.past + p.window_frames), 0, last) - self.f0]
                for j in range(lo, hi)]
        x = (torch.from_numpy(np.stack(rows)) - self.a.mean) / self.a.std
        return (self.a.run(x).clamp(0, 1) * 100).numpy()

    def _trim(self) -> None:
        """Drop what no later frame needs: features before the next window, cepstra before the next deltas, audio
        before the next spectrum."""
        keep_f = max(self.f0, self.emitted - self.past)
        self.feats, self.f0 = self.feats[keep_f - self.f0:], keep_f
        keep_c = max(self.c0, self.f0 + len(self.feats) - self.a.params.delta_width)
        self.ceps, self.c0 = self.ceps[keep_c - self.c0:], keep_c
        keep_s = (self.c0 + len(self.ceps)) * SAMPLES_PER_FRAME - self.reach
        if keep_s > self.s0:
            self.audio, self.s0 = self.audio[keep_s - self.s0:], keep_s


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
        fh.write(csv_line(rig.channels))
        for row in scaled:
            fh.write(",".join(f"{v:.6g}" for v in row) + "\n")


LIVELINK_ANGLES = ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw",
                   "RightEyePitch", "RightEyeRoll"]


def livelink_rows(values: np.ndarray, rig: Rig, start: int = 0, fps_in: float = 30.0,
                  fps_out: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """The output frame numbers and their rows on ARKit's 52 (0-1, the app's order) for `fps_in` frames (n, rig.width;
    0-100) whose first is frame `start`: every output frame from the first input frame's time to the last's.

    Channels of `rig` are placed by name (or alias) onto ARKit's 52, linearly interpolated; those it lacks are 0.
    """
    arkit = builtin("arkit52")
    pairs = mapping(rig, arkit)
    if not pairs:
        raise ValueError(f"rig {rig.name} shares no channel with ARKit's 52: use --format csv or json")
    if not len(values):
        return np.zeros(0, np.int64), np.zeros((0, arkit.width))
    t_in = (start + np.arange(len(values))) / fps_in
    frames = np.arange(int(np.ceil(t_in[0] * fps_out - 1e-6)), int(np.floor(t_in[-1] * fps_out + 1e-6)) + 1)
    t_out = frames / fps_out
    up = np.zeros((len(t_out), arkit.width))
    for i, j in pairs:
        up[:, j] = np.interp(t_out, t_in, values[:, i]) / 100
    return frames, up


def write_livelink(path: Path, values: np.ndarray, rig: Rig, fps_in: float = 30.0, fps_out: float = 60.0) -> None:
    """Live Link Face CSV in the app's own column order: Timecode, BlendshapeCount, the 52 ARKit names (0-1), 9 angles, 60 FPS.

    Channels of `rig` are placed by name (or alias) onto ARKit's 52 (`livelink_rows`); those it lacks are written as 0.
    """
    arkit = builtin("arkit52")
    frames, up = livelink_rows(values, rig, 0, fps_in, fps_out)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(["Timecode", "BlendshapeCount", *arkit.channels, *LIVELINK_ANGLES]) + "\n")
        for i, t in enumerate(frames / fps_out):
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
