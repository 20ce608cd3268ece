"""QA gates: which aligned takes are fit to train on, judged from their align reports alone (pure, no I/O)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from capture.session import RIG_SOURCES
from dag.errors import InputError

VERSION = 1


class QAError(InputError):
    """A bad `qa:` block or accept record; the message names the key."""


@dataclass(frozen=True)
class Gates:
    """params.yaml `qa:` (a limit of null turns its gate off)."""

    min_audio_dbfs: float | None = -50.0
    min_offset_z: float | None = 4.0
    max_offset_s: float | None = 0.15
    max_masked_fraction: float | None = 0.2
    max_dropped_fraction: float | None = 0.05
    max_drift_ppm: float | None = 250.0
    accept: dict = field(default_factory=dict)

    @classmethod
    def from_params(cls, block: Any) -> "Gates":
        """Gates from the `qa:` block; QAError names an unknown key or a value that is not a number."""
        block = block or {}
        if not isinstance(block, dict):
            raise QAError("params.yaml: qa: expected a mapping of gates")
        known = {f for f in cls.__dataclass_fields__}
        for key, value in block.items():
            if key not in known:
                raise QAError(f"params.yaml: qa.{key}: unknown gate (gates: {', '.join(sorted(known - {'accept'}))})")
            if key != "accept" and value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise QAError(f"params.yaml: qa.{key}: expected a number or null, got {value!r}")
        accept = block.get("accept") or {}
        if not isinstance(accept, dict):
            raise QAError("params.yaml: qa.accept: expected a mapping TAKE: {gates: [...], reason: ...}")
        for take, body in accept.items():
            if not isinstance(body, dict) or not isinstance(body.get("gates"), list):
                raise QAError(f"params.yaml: qa.accept.{take}: expected {{gates: [GATE or all], reason: TEXT}}")
        return cls(**{k: (float(v) if v is not None and k != "accept" else v) for k, v in block.items()} | {"accept": accept})

    def names(self) -> list[str]:
        """Every gate's name, in a fixed order."""
        return [f for f in self.__dataclass_fields__ if f != "accept"]


@dataclass(frozen=True)
class Failure:
    """One gate a take failed: its measured value, the limit and a sentence a person can act on."""

    gate: str
    value: float | None
    limit: float
    reason: str


def measures(report: dict) -> dict[str, Any]:
    """What the gates look at, from one align report."""
    frames = max(int(report.get("frames", 0)), 1)
    dropped = int(report.get("dropped_camera_frames", 0))
    checked = bool(report.get("mouth_channels"))
    audio = float(report.get("audio_drift_ppm", 0.0))
    video = float(report.get("video_drift_ppm", 0.0))
    rig_take = report.get("session_source") in RIG_SOURCES
    level = report.get("audio_level_dbfs")  # absent from reports align wrote before it measured the level
    return {
        "frames": frames,
        "audio_dbfs": None if level is None else float(level),
        "audio_peak_dbfs": None if level is None else float(report.get("audio_peak_dbfs", level)),
        "audio_active_fraction": None if level is None else float(report.get("audio_active_fraction", 0.0)),
        "offset_checked": checked,
        "offset_z": float(report.get("confidence_z", 0.0)) if checked else None,
        "offset_s": float(report.get("residual_s", 0.0)) if checked else None,
        "corrected": bool(report.get("corrected", False)),
        "masked_fraction": int(report.get("masked_frames", 0)) / frames,
        "dropped_fraction": dropped / (frames + dropped),
        "drift_ppm": None if rig_take and not report.get("audio_clock") else (audio if abs(audio) >= abs(video) else video),
        "audio_drift_ppm": audio,
        "video_drift_ppm": video,
    }


def failures(m: dict[str, Any], g: Gates) -> list[Failure]:
    """The gates a take's measures fail, in gate order (empty: it passes)."""
    out: list[Failure] = []
    level = m["audio_dbfs"]  # None: an align report from before align measured it; not held against the take
    if g.min_audio_dbfs is not None and level is not None and level < g.min_audio_dbfs:
        out.append(Failure("min_audio_dbfs", level, g.min_audio_dbfs,
                           f"audio silent (level {level:.1f} dBFS, peak {m['audio_peak_dbfs']:.1f} dBFS; "
                           f"limit {g.min_audio_dbfs:g} dBFS): check the microphone (dead or muted?)"))
    if m["offset_checked"]:
        confident = g.min_offset_z is None or m["offset_z"] >= g.min_offset_z  # an unconfident offset is no measure
        if not confident:
            out.append(Failure("min_offset_z", m["offset_z"], g.min_offset_z,
                               f"audio/mouth offset check not confident (z {m['offset_z']:.2f} < {g.min_offset_z:g}): sync unverified"))
        if confident and g.max_offset_s is not None and abs(m["offset_s"]) > g.max_offset_s:
            out.append(Failure("max_offset_s", m["offset_s"], g.max_offset_s,
                               f"audio {m['offset_s'] * 1000:+.0f} ms off its recorded stamp (limit {g.max_offset_s * 1000:g} ms): "
                               "stamp or clock suspect"))
    if g.max_masked_fraction is not None and m["masked_fraction"] > g.max_masked_fraction:
        out.append(Failure("max_masked_fraction", m["masked_fraction"], g.max_masked_fraction,
                           f"{m['masked_fraction']:.0%} of frames masked (tracker lost; limit {g.max_masked_fraction:.0%})"))
    if g.max_dropped_fraction is not None and m["dropped_fraction"] > g.max_dropped_fraction:
        out.append(Failure("max_dropped_fraction", m["dropped_fraction"], g.max_dropped_fraction,
                           f"{m['dropped_fraction']:.1%} of camera frames dropped (limit {g.max_dropped_fraction:.1%})"))
    if g.max_drift_ppm is not None:
        if m["drift_ppm"] is None:
            out.append(Failure("max_drift_ppm", None, g.max_drift_ppm,
                               "drift not measured: the capture's audio clock (audio_clock.csv) is missing"))
        elif abs(m["drift_ppm"]) > g.max_drift_ppm:
            out.append(Failure("max_drift_ppm", m["drift_ppm"], g.max_drift_ppm,
                               f"clock drift {m['drift_ppm']:+.0f} ppm (limit {g.max_drift_ppm:g} ppm)"))
    return out


def verdict(take: str, report: dict, g: Gates) -> dict[str, Any]:
    """One take's QA record: its measures, the gates it failed, which of those are accepted, and whether it passes."""
    m = measures(report)
    failed = failures(m, g)
    acc = g.accept.get(take) or {}
    allowed = set(acc.get("gates") or [])
    held = [f for f in failed if f.gate not in allowed and "all" not in allowed]
    return {
        "take": take,
        "passed": not held,
        "failed": [{"gate": f.gate, "value": f.value, "limit": f.limit, "reason": f.reason,
                    "accepted": f not in held} for f in failed],
        "accepted": {"gates": sorted(allowed), "reason": str(acc.get("reason", ""))} if acc else None,
        "measures": m,
    }


def summary(verdicts: list[dict]) -> dict[str, Any]:
    """Counts of passed, held back and accepted takes, and how many each gate held back."""
    by_gate: dict[str, int] = {}
    for v in verdicts:
        for f in v["failed"]:
            if not f["accepted"]:
                by_gate[f["gate"]] = by_gate.get(f["gate"], 0) + 1
    return {"takes": len(verdicts), "passed": sum(v["passed"] for v in verdicts),
            "held_back": sorted(v["take"] for v in verdicts if not v["passed"]),
            "accepted": sorted(v["take"] for v in verdicts if v["accepted"] and any(f["accepted"] for f in v["failed"])),
            "held_back_by_gate": dict(sorted(by_gate.items()))}
