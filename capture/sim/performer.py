"""The synthetic performer: real speech, a face driven by it, and a rig that records both imperfectly."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .. import channels as C
from . import behaviour as B
from .faults import FaultConfig, FaultPlan, draw, frame_times, solver_noise
from .script import script
from .speech import Espeak, Voice
from .visemes import Segment, coarticulate, is_stressed, renamed

# The performers the simulator can play, per data set: voice, speaking style and the face region its
# solver exports (the paper's female actor reads F1-F4, lower face; the male actor M1-M2, whole face).
ACTORS = {
    "F1": ("F", Voice("en-us+f3", 165, 62, 55), 1.00, 0.035, "lower"),
    "F2": ("F", Voice("en-us+f3", 150, 58, 65), 1.05, 0.035, "lower"),
    "F3": ("F", Voice("en-us+f3", 175, 66, 50), 0.95, 0.035, "lower"),
    "F4": ("F", Voice("en-us+f3", 158, 60, 70), 1.00, 0.035, "lower"),
    "M1": ("M", Voice("en-us+m3", 155, 38, 50), 0.90, 0.045, "full"),
    "M2": ("M", Voice("en-us+m3", 145, 34, 60), 0.90, 0.045, "full"),
}
AUDIO_RATE = 48000  # the simulated rig's host microphone


@dataclass
class Take:
    """One simulated take before it is written: media, solver rows and the injected truth."""

    take_id: str
    subset: str
    actor_id: str
    face_region: str
    text: str
    fps: float
    capture_start: float
    frame_seq: np.ndarray  # camera sequence numbers delivered
    frame_time: np.ndarray  # their capture-clock timestamps
    clean: np.ndarray  # (all camera frames, 51) true blendshapes, 0-100
    head: np.ndarray  # (all camera frames, 6)
    solver_rows: np.ndarray  # indices into camera frames that the solver exported
    solver_values: np.ndarray  # (rows, 51), noisy
    solver_head: np.ndarray
    tracking: np.ndarray  # (rows,) 1/0
    audio: np.ndarray  # int16 at AUDIO_RATE nominal
    audio_first_sample_reported: float
    audio_timestamps: np.ndarray  # (k, 2): sample index, host capture-clock time of that sample
    plan: FaultPlan
    truth: dict = field(default_factory=dict)


def _seed(*parts: object) -> int:
    return int.from_bytes(hashlib.sha256(":".join(map(str, parts)).encode()).digest()[:8], "little")


def speak(subset: str, seconds: float, seed: int | str, take_index: int):
    """Sentences of the subset's script spoken with pauses until `seconds` of speech: audio, rate, segments, text."""
    rng = np.random.default_rng(_seed(seed, subset, take_index, "pauses"))
    return read_aloud(lambda batch: script(subset, take_index * 1000 + batch, seed, 4), ACTORS[subset][1], seconds, rng)


def read_aloud(sentences: Callable[[int], list[str]], voice: Voice, seconds: float, rng: np.random.Generator,
               rename: dict[str, str] | None = None) -> tuple[np.ndarray, int, list[Segment], list[str]]:
    """Batches of sentences (`sentences(batch)`) spoken in `voice` with pauses drawn from `rng` until `seconds` of
    speech: audio, rate, phoneme segments (eSpeak mnemonics `rename`d, stress marks kept) and the sentences read."""
    engine = Espeak()
    engine.reset()  # eSpeak keeps state between utterances: each take starts from a fresh engine
    rate = engine.rate
    cursor = int(rate * rng.uniform(0.3, 0.6))
    pieces: list[np.ndarray] = [np.zeros(cursor, np.int16)]
    segments: list[Segment] = []
    read: list[str] = []
    batch = 0
    while cursor < (seconds - 1.0) * rate and len(read) < 1000:
        for text in sentences(batch):
            if cursor >= (seconds - 1.0) * rate:
                break
            utt = engine.synth(text, voice)
            starts = [p.sample for p in utt.phonemes] + [len(utt.audio)]
            for i, ph in enumerate(utt.phonemes):
                end = max(starts[i + 1], starts[i] + 1)
                segments.append(Segment(renamed(ph.name, rename), (cursor + starts[i]) / rate, (cursor + end) / rate))
            gap = np.zeros(int(rate * rng.uniform(0.25, 0.9)), np.int16)
            pieces += [utt.audio, gap]
            cursor += len(utt.audio) + len(gap)
            read.append(text)
        batch += 1
    return np.concatenate(pieces), rate, segments, read


def _resample(x: np.ndarray, rate_in: float, rate_out: float) -> np.ndarray:
    import soxr

    return soxr.resample(x.astype(np.float32), rate_in, rate_out, quality="HQ")


def perform(subset: str, take_index: int, seconds: float, seed: int, faults: FaultConfig, fps: float = 30.0) -> Take:
    """Simulate one take of about `seconds` seconds of `subset`."""
    if subset not in ACTORS:
        raise ValueError(f"unknown subset {subset!r} (expected one of {', '.join(ACTORS)})")
    rng = np.random.default_rng(_seed(seed, subset, take_index))
    actor, voice, gain, lead, face_region = ACTORS[subset]
    take_id = f"sim-{take_index:03d}"

    speech, rate, segments, sentences = speak(subset, seconds, seed, take_index)
    speech_s = len(speech) / rate

    # the rig's timeline on the capture clock
    capture_start = float(rng.uniform(1000, 5000))
    n_frames = int(np.ceil((speech_s + 0.5) * fps))
    plan = draw(faults, n_frames, fps, rng)
    t_cam = frame_times(n_frames, fps, capture_start, plan, rng)
    speech_start = capture_start + 0.25  # the actor starts speaking just after the camera

    # the face at each exposure, from the speech at that moment
    tau = t_cam - speech_start
    names = C.names()
    clean = np.zeros((n_frames, 51), np.float32)
    lower = C.region_names("lower")
    lower_idx = [C.index_of(n) for n in lower]
    clean[:, lower_idx] = coarticulate(segments, tau, lower, lead_s=lead, gain=gain)
    f0 = B.pitch_track(speech, rate, np.clip(tau, 0, speech_s))
    stress = np.zeros(n_frames, np.float32)
    for seg in segments:
        if is_stressed(seg.name):
            k = int(np.searchsorted(tau, seg.start))
            if k < n_frames:
                stress[k] = 1.0
    voiced = f0[f0 > 0]
    base = float(np.median(voiced)) if len(voiced) else 150.0
    up = {n: i for i, n in enumerate(names)}
    eyes = B.blinks(n_frames, fps, rng)
    clean[:, up["EyeBlink_L"]], clean[:, up["EyeBlink_R"]] = eyes[:, 0], eyes[:, 1]
    brow = B.brows(f0, stress, fps, base, rng)
    for j, n in enumerate(["BrowsU_C", "BrowsU_L", "BrowsU_R", "BrowsD_L", "BrowsD_R"]):
        clean[:, up[n]] = brow[:, j]
    g = B.gaze(n_frames, fps, rng)
    for j, n in enumerate(["EyeDown_L", "EyeIn_L", "EyeOut_L", "EyeUp_L", "EyeDown_R", "EyeIn_R", "EyeOut_R", "EyeUp_R"]):
        clean[:, up[n]] = g[:, j]
    smile = clean[:, up["MouthSmile_L"]]
    clean[:, up["EyeSquint_L"]] = clean[:, up["EyeSquint_R"]] = 0.3 * smile
    head = B.head_pose(n_frames, fps, stress, rng)

    # what the camera delivered and what the solver exported
    delivered = np.setdiff1d(np.arange(n_frames), np.array(plan.dropped_frames, dtype=np.int64))
    keep = np.ones(n_frames, bool)
    tracking = np.ones(n_frames, np.int8)
    for first, last, kind in plan.dropouts:
        if kind == "missing":
            keep[first:last + 1] = False
        else:
            tracking[first:last + 1] = 0
    rows = delivered[keep[delivered]]
    values = solver_noise(clean[rows], plan, rng)
    lost = tracking[rows] == 0
    if lost.any():  # a lost tracker exports its last pose, or zeros at the very start
        for i in np.flatnonzero(lost):
            values[i] = values[i - 1] if i > 0 else 0
    solver_head = head[rows] + (rng.normal(0, 0.2, head[rows].shape) if plan.noise_sd else 0)

    # the host microphone: starts at its own moment, runs on its own clock
    true_audio_start = capture_start + plan.audio_offset_s
    capture_end = float(t_cam[-1] + 1 / fps)
    audio_rate_true = AUDIO_RATE * (1 + plan.audio_drift_ppm * 1e-6)
    lead_in = speech_start - true_audio_start  # seconds of room tone before speech starts
    dur = capture_end - true_audio_start + 0.2
    room = rng.normal(0, 1, int(dur * audio_rate_true) + 1).astype(np.float32) * 12.0
    sp = _resample(speech, rate, audio_rate_true)  # speech sampled by the drifting device clock
    at = int(round(lead_in * audio_rate_true))
    mix = room
    if at >= 0:
        end = min(len(mix), at + len(sp))
        mix[at:end] += sp[: end - at]
    else:
        n = min(len(mix), len(sp) + at)
        mix[:n] += sp[-at:-at + n]
    audio = np.clip(mix, -32768, 32767).astype(np.int16)
    reported = true_audio_start + plan.reported_offset_error_s
    block = 1024  # one host timestamp per audio callback block
    idx = np.arange(0, len(audio), block)
    stamp = true_audio_start + plan.reported_offset_error_s + idx / audio_rate_true
    stamp = stamp + np.abs(rng.normal(0, 0.0005, len(idx)))  # callbacks arrive late, never early

    truth = {
        "schema_version": 1,
        "take_id": take_id,
        "subset": subset,
        "seed": seed,
        "faults": plan.to_dict(),
        "audio_first_sample_true": true_audio_start,
        "audio_first_sample_reported": reported,
        "speech_start": speech_start,
        "video_first_frame": float(t_cam[0]),
        "note": "for tests only: session.json never states offset or drift",
    }
    return Take(take_id, subset, actor, face_region, " ".join(sentences), fps, capture_start, delivered,
                t_cam[delivered], clean, head, rows, values, solver_head, tracking[rows], audio, reported,
                np.stack([idx, stamp], axis=1), plan, truth)
