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


def _heard(level: float, peak: float, active: float) -> dict:
    """That report (offset z 1.77) with the audio level align now measures."""
    return {**_report(1.77, 0.488), "audio_level_dbfs": level, "audio_peak_dbfs": peak, "audio_active_fraction": active}


def test_silent_audio_fails_its_own_gate_first_naming_the_microphone():
    failed = failures(measures(_heard(-120.0, -120.0, 0.0)), Gates())  # a dead microphone: digital zeros
    assert [(f.gate, f.value, f.limit) for f in failed] == [("min_audio_dbfs", -120.0, -50.0), ("min_offset_z", 1.77, 4.0)]
    assert failed[0].reason == ("audio silent (level -120.0 dBFS, peak -120.0 dBFS; limit -50 dBFS): "
                                "check the microphone (dead or muted?)")
    hiss = failures(measures(_heard(-68.5, -54.2, 0.0)), Gates())  # a muted one: the simulator's room tone alone
    assert hiss[0].gate == "min_audio_dbfs" and "level -68.5 dBFS, peak -54.2 dBFS" in hiss[0].reason
    assert failures(measures(_heard(-68.5, -54.2, 0.0)), Gates(min_audio_dbfs=None))[0].gate == "min_offset_z"


def test_speech_passes_the_silence_gate_and_an_old_report_is_not_held_against_it():
    speaking = {**_heard(-16.7, -3.4, 0.46), "confidence_z": 5.0, "residual_s": 0.01}  # FG 1114_2_02 measures this
    assert failures(measures(speaking), Gates()) == []
    old = {**_report(5.0, 0.01)}  # written before align measured the level
    assert measures(old)["audio_dbfs"] is None and failures(measures(old), Gates()) == []
    assert Gates().names()[0] == "min_audio_dbfs" and Gates.from_params({"min_audio_dbfs": -60}).min_audio_dbfs == -60.0
