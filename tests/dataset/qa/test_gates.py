"""QA gates judged from align reports (dataset/qa/gates.py)."""

from __future__ import annotations

from dataset.qa.gates import Gates, failures, measures


def _report(z: float, residual_s: float) -> dict:
    """An align report of a 20 s add-take whose offset check found `residual_s` at confidence `z`."""
    return {"frames": 1218, "masked_frames": 0, "dropped_camera_frames": 0, "mouth_channels": ["JawOpen"],
            "confidence_z": z, "residual_s": residual_s, "audio_drift_ppm": 0.0, "video_drift_ppm": 0.0,
            "session_source": "add-take", "audio_clock": False}


def test_an_unconfident_offset_is_not_held_against_its_stamp():
    failed = failures(measures(_report(1.77, 0.488)), Gates())  # as silent audio gives: a peak that means nothing
    assert [(f.gate, f.reason) for f in failed] == [
        ("min_offset_z", "audio/mouth offset check not confident (z 1.77 < 4): sync unverified")]
    assert [f.gate for f in failures(measures(_report(5.0, 0.488)), Gates())] == ["max_offset_s"]
