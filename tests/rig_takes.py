"""Small synthetic takes of a custom rig, as a DCC script exports them: a names file, a frames x channels matrix, audio."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import soundfile as sf

NAMES = ["jaw_drop", "lip_round", "lip_wide", "brow_up_l", "brow_up_r", "cheek_puff"]


def write_take(folder: Path, seed: int, seconds: float = 8.0, fps: int = 30, rate: int = 16000,
               names: list[str] | None = None) -> tuple[Path, Path, Path]:
    """values.npy (0-1), names.npy and audio.wav whose loudness drives the mouth; returns their paths."""
    names = names or NAMES
    rng = np.random.default_rng(seed)
    frames = int(seconds * fps)
    env = np.clip(np.convolve(rng.normal(0, 1, frames), np.ones(6) / 6, "same"), 0, None)
    env = env / (env.max() + 1e-9)
    values = np.zeros((frames, len(names)))
    values[:, 0] = 0.8 * env
    values[:, 1] = 0.5 * np.roll(env, 3)
    values[:, 2] = 0.3 * (1 - env) * env
    values[:, 3] = values[:, 4] = 0.2 * (rng.random(frames) > 0.95)
    t = np.arange(int(seconds * rate)) / rate
    loud = np.repeat(env, rate // fps)[: len(t)]
    loud = np.pad(loud, (0, len(t) - len(loud)))
    audio = 0.3 * loud * np.sin(2 * np.pi * (180 + 40 * np.sin(3 * t)) * t) + 0.005 * rng.normal(0, 1, len(t))
    folder.mkdir(parents=True, exist_ok=True)
    np.save(folder / "values.npy", values)
    np.save(folder / "names.npy", np.array(names))
    sf.write(folder / "audio.wav", audio.astype(np.float32), rate, subtype="PCM_16")
    return folder / "values.npy", folder / "names.npy", folder / "audio.wav"
