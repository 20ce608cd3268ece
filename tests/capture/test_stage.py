"""The capture stage in a real workspace: items are takes, outputs are session folders."""

from __future__ import annotations

from capture.session import Session
from tests.conftest import a2f


def test_capture_stage_writes_session_folders(tmp_path):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), check=True)
    sets = ["--set", "capture.takes=[F1/sim-000, M2/sim-004]", "--set", "capture.take_seconds=6"]
    a2f(ws, "run", "capture", "-j", "2", *sets, check=True)
    for item, region in (("F1/sim-000", "lower"), ("M2/sim-004", "full")):
        session = Session.read(ws / "raw" / item)
        assert session.face_region == region and session.take_id == item.split("/")[1]
        assert (ws / "raw" / item / "audio.wav").stat().st_size > 100_000
        assert session.camera["model"] == f"replay:{item.split('/')[1]}" and (ws / "raw" / item / "rgb.avi").is_file()
    assert "Everything is up to date." in a2f(ws, "status", "capture", *sets, check=True).stdout


def test_bad_take_name_fails_that_item_with_one_line(tmp_path):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), check=True)
    proc = a2f(ws, "run", "capture", "--set", "capture.takes=[F9/take]", "--set", "capture.take_seconds=8")
    assert proc.returncode == 1
    assert "capture.takes: 'F9/take' is not SUBSET/sim-NNN" in proc.stderr and "Traceback" not in proc.stderr
    assert not (ws / "fixtures" / "F9").exists()


def test_simulate_command_rejects_unknown_subset(tmp_path):
    proc = a2f(tmp_path, "simulate", str(tmp_path / "out"), "--subsets", "F1,X9")
    assert proc.returncode == 2 and "unknown subset 'X9'" in proc.stderr


def test_audio_only_fixtures_replay_without_video(tmp_path):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), check=True)
    sets = ["--set", "capture.takes=[F3/sim-001]", "--set", "capture.take_seconds=6", "--set", "capture.video=none"]
    a2f(ws, "run", "capture", *sets, check=True)
    session = Session.read(ws / "raw" / "F3" / "sim-001")
    assert session.video == {} and session.source == "replay"
