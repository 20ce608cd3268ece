"""Rig faults as a real capture has them: A/V offset, audio clock drift, dropped frames, jitter, solver dropouts, noise."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass
class FaultConfig:
    """Which faults to inject and how large; defaults are like a real rig's."""

    offset: bool = True
    offset_range_s: tuple[float, float] = (0.05, 0.30)  # |audio start - video start|, either sign
    host_latency_error_s: float = 0.04  # sd of the error in the host's own audio start stamp
    drift: bool = True
    drift_max_ppm: float = 100.0
    video_drift_max_ppm: float = 30.0
    dropped_frames: bool = True
    drop_fraction: tuple[float, float] = (0.001, 0.01)
    jitter: bool = True
    jitter_sd_s: float = 0.0008
    dropouts: bool = True
    dropouts_per_minute: float = 2.5
    dropout_max_s: float = 0.5
    noise: bool = True
    noise_sd: float = 1.2  # blendshape units (0-100)

    @classmethod
    def none(cls) -> "FaultConfig":
        """A perfect rig."""
        return cls(offset=False, drift=False, dropped_frames=False, jitter=False, dropouts=False, noise=False)

    @classmethod
    def from_params(cls, params: dict | None) -> "FaultConfig":
        """Build from a params mapping (`enabled: false` turns all off); unknown keys are errors."""
        params = dict(params or {})
        if params.pop("enabled", True) is False:
            return cls.none()
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(params) - known)
        if unknown:
            raise ValueError(f"capture faults: unknown key '{unknown[0]}' (known: {', '.join(sorted(known))})")
        for key in ("offset_range_s", "drop_fraction"):
            if key in params:
                params[key] = tuple(params[key])
        return cls(**params)


@dataclass
class FaultPlan:
    """The faults drawn for one take; what truth.json records (session.json never states these)."""

    audio_offset_s: float = 0.0  # true audio first-sample time minus video first-frame time
    reported_offset_error_s: float = 0.0  # what the host stamp gets wrong
    audio_drift_ppm: float = 0.0  # audio device clock: true rate = nominal * (1 + ppm 1e-6)
    video_drift_ppm: float = 0.0
    dropped_frames: list[int] = field(default_factory=list)  # camera sequence numbers never delivered
    dropouts: list[tuple[int, int, str]] = field(default_factory=list)  # [first, last] frame, "missing" | "lost"
    jitter_sd_s: float = 0.0
    noise_sd: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return asdict(self)


def draw(cfg: FaultConfig, n_frames: int, fps: float, rng: np.random.Generator) -> FaultPlan:
    """Draw one take's faults."""
    plan = FaultPlan()
    if cfg.offset:
        lo, hi = cfg.offset_range_s
        plan.audio_offset_s = float(rng.uniform(lo, hi) * rng.choice([-1, 1]))
        plan.reported_offset_error_s = float(np.clip(rng.normal(0, cfg.host_latency_error_s), -0.1, 0.1))
    if cfg.drift:
        plan.audio_drift_ppm = float(rng.uniform(-cfg.drift_max_ppm, cfg.drift_max_ppm))
        plan.video_drift_ppm = float(rng.uniform(-cfg.video_drift_max_ppm, cfg.video_drift_max_ppm))
    if cfg.dropped_frames:
        frac = rng.uniform(*cfg.drop_fraction)
        count = max(1, int(round(frac * n_frames)))
        plan.dropped_frames = sorted(int(k) for k in rng.choice(np.arange(1, n_frames - 1), count, replace=False))
    if cfg.jitter:
        plan.jitter_sd_s = cfg.jitter_sd_s
    if cfg.dropouts:
        minutes = n_frames / fps / 60
        count = int(rng.poisson(cfg.dropouts_per_minute * minutes))
        max_len = max(1, int(cfg.dropout_max_s * fps))
        for _ in range(count):
            length = int(rng.integers(1, max_len + 1))
            first = int(rng.integers(0, max(1, n_frames - length)))
            plan.dropouts.append((first, first + length - 1, str(rng.choice(["missing", "lost"]))))
        plan.dropouts.sort()
    if cfg.noise:
        plan.noise_sd = cfg.noise_sd
    return plan


def frame_times(n_frames: int, fps: float, start: float, plan: FaultPlan, rng: np.random.Generator) -> np.ndarray:
    """Capture-clock exposure times of every camera frame (dropped ones included)."""
    period = 1.0 / (fps * (1 + plan.video_drift_ppm * 1e-6))
    t = start + np.arange(n_frames) * period
    if plan.jitter_sd_s:
        t = t + np.clip(rng.normal(0, plan.jitter_sd_s, n_frames), -4 * plan.jitter_sd_s, 4 * plan.jitter_sd_s)
    return t


def solver_noise(values: np.ndarray, plan: FaultPlan, rng: np.random.Generator) -> np.ndarray:
    """Blendshape values with the solver's measurement noise, kept in 0-100."""
    if not plan.noise_sd:
        return values
    return np.clip(values + rng.normal(0, plan.noise_sd, values.shape), 0, 100).astype(np.float32)
