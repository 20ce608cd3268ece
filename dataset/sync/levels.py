"""A take's audio level by video frame (pure, no I/O): what the QA gate min_audio_dbfs reads."""

from __future__ import annotations

import warnings

import numpy as np

from dataset.rates import SAMPLES_PER_FRAME

SILENCE_DBFS = -120.0  # the level reports give digital silence (a finite floor: no -inf in JSON)
LOUD_PERCENTILE = 95  # a take's level is its frames' RMS at this percentile: a lone click is not speech
ACTIVE_RANGE_DB, ACTIVE_FLOOR_DBFS = 40.0, -60.0  # an active frame: within this of the loudest, and above this


def audio_levels(audio: np.ndarray) -> dict[str, float]:
    """The audio's level by video frame (SAMPLES_PER_FRAME samples each): `audio_level_dbfs` (frame RMS at
    LOUD_PERCENTILE), `audio_peak_dbfs` (largest sample) and `audio_active_fraction`; dBFS floored at SILENCE_DBFS
    and rounded to 0.1 dB, the fraction to 4 places."""
    k = len(audio) // SAMPLES_PER_FRAME
    if k == 0:
        return {"audio_level_dbfs": SILENCE_DBFS, "audio_peak_dbfs": SILENCE_DBFS, "audio_active_fraction": 0.0}
    frames = np.asarray(audio[: k * SAMPLES_PER_FRAME], np.float32).reshape(k, SAMPLES_PER_FRAME)
    power = np.concatenate([np.square(frames[i:i + 4096], dtype=np.float64).mean(axis=1)  # 4096 frames at a time:
                            for i in range(0, k, 4096)])  # an hour's take needs no second copy of its audio
    power = np.where(np.isfinite(power), power, 0.0)  # a frame with a non-finite sample carries no level
    db = 10 * np.log10(np.maximum(power, 10 ** (SILENCE_DBFS / 10)))
    active = (db >= db.max() - ACTIVE_RANGE_DB) & (db > ACTIVE_FLOOR_DBFS)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN take: its peak is no number
        peak = float(max(np.nanmax(frames), -np.nanmin(frames)))
    peak = peak if np.isfinite(peak) else 0.0  # a take of non-finite samples reads as silence
    return {"audio_level_dbfs": round(float(np.percentile(db, LOUD_PERCENTILE)), 1),
            "audio_peak_dbfs": round(float(20 * np.log10(max(peak, 10 ** (SILENCE_DBFS / 20)))), 1),
            "audio_active_fraction": round(float(active.mean()), 4)}
