"""`a2f add-take` of an external export (dataset/ingest/addtake.py): the frame rate it records for the take."""

from __future__ import annotations

import json

import pytest

from tests.conftest import a2f

LL = "data/livelink-neurosync"


@pytest.fixture
def ws(tmp_path):
    a2f(tmp_path, "init", str(tmp_path / "ws"), "--no-simulator", check=True)
    return tmp_path / "ws"


def _add(ws, shared, *extra):
    return a2f(ws, "add-take", "--solver", str(shared / LL / "testset.csv"), "--audio", str(shared / LL / "audio.wav"),
               "--subset", "LL", "--take", "t", *extra)


def test_fps_against_a_timestamped_exports_own_rate_is_refused_naming_both(ws, shared):
    proc = _add(ws, shared, "--fps", "30")
    assert proc.returncode == 2 and proc.stderr.splitlines() == [
        f"a2f: error: {shared / LL / 'testset.csv'}: --fps 30, but its timestamps give 59.88 fps (more than 2% apart): "
        "leave --fps out for a timestamped export"]
    assert not (ws / "raw" / "LL").exists()


def test_a_timestamped_export_records_its_timestamps_rate_not_fps(ws, shared):
    _add(ws, shared, "--fps", "60").check_returncode()  # within 2 % of the timestamps' 59.88
    session = json.loads((ws / "raw" / "LL" / "t" / "session.json").read_text())
    assert session["fps"] == 59.88
