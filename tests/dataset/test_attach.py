"""A captured take gets its labels at capture time and its solver export afterwards (`a2f attach-solver`)."""

from __future__ import annotations

import json

import pandas as pd
import pyarrow.parquet as pq
import pytest

from capture.session import Session
from capture.sim.export import write_take
from capture.sim.faults import FaultConfig
from capture.sim.performer import perform
from tests.conftest import a2f


@pytest.fixture(scope="module")
def fixture_take(tmp_path_factory):
    """An audio-only recorded take from a perfect rig (its first export row is its first video frame)."""
    folder = tmp_path_factory.mktemp("fixture") / "take"
    folder.mkdir()
    write_take(perform("M1", 0, 6.0, seed=4, faults=FaultConfig.none()), folder)
    return folder


@pytest.fixture()
def live(tmp_path, fixture_take):
    """A workspace with one take captured (replayed) under the capture flags' labels, its export removed."""
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    proc = a2f(ws, "capture", "--replay", str(fixture_take), "--subset", "M2", "--actor", "M", "--take", "live1",
               "--face-region", "full")
    assert proc.returncode == 0, proc.stderr
    take = ws / "raw" / "M2" / "live1"
    (take / "solver.csv").unlink()  # as a live capture leaves it: no solver has run yet
    return ws, take


def test_capture_flags_label_the_take(live):
    _, take = live
    session = Session.read(take)
    assert (session.subset, session.actor_id, session.take_id, session.face_region) == ("M2", "M", "live1", "full")


def test_bad_capture_label_is_one_line(tmp_path, fixture_take):
    proc = a2f(tmp_path, "capture", "--replay", str(fixture_take), "--subset", "../M2", "--take", "x")
    assert proc.returncode == 2 and "--subset '../M2'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_export_on_the_video_clock_imports_on_the_capture_clock(live, fixture_take, tmp_path):
    ws, take = live
    original = pd.read_csv(fixture_take / "solver.csv")
    from_zero = original.assign(timestamp=original["timestamp"] - original["timestamp"].iloc[0])
    export = tmp_path / "faceshift_export.csv"
    from_zero.to_csv(export, index=False)
    proc = a2f(ws, "attach-solver", str(take), str(export), "--clock", "video")
    assert proc.returncode == 0, proc.stderr
    session = Session.read(take)
    assert session.solver.startswith("solver-") and session.solver_time_shift_s == pytest.approx(session.capture_start)
    a2f(ws, "run", "import", check=True)
    times = pq.read_table(ws / "imported" / "M2" / "live1" / "blendshapes.parquet").column("time").to_numpy()
    assert times == pytest.approx(original["timestamp"].to_numpy()[: len(times)], abs=1e-5)


def test_refused_export_leaves_the_take_as_it_was(live, tmp_path):
    ws, take = live
    before = {p.name: p.read_bytes() for p in take.iterdir()}
    bad = tmp_path / "bad.csv"
    bad.write_text("timestamp,frame,tracking,JawOpen\n0.0,0,1,10\n0.0,1,1,11\n")
    proc = a2f(ws, "attach-solver", str(take), str(bad))
    assert proc.returncode == 2 and "line 3, column timestamp: duplicate time" in proc.stderr
    assert {p.name: p.read_bytes() for p in take.iterdir()} == before


def test_a_second_export_needs_replace(live, fixture_take):
    ws, take = live
    a2f(ws, "attach-solver", str(take), str(fixture_take / "solver.csv"), "--clock", "capture", check=True)
    again = a2f(ws, "attach-solver", str(take), str(fixture_take / "solver.csv"), "--clock", "capture")
    assert again.returncode == 2 and "already has a solver export" in again.stderr
    doc = json.loads((take / "session.json").read_text())
    assert doc["solver_time_shift_s"] == 0.0 and doc["schema_version"] == 3
