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


def _matrix(tmp_path, names, values, npz=False):
    import numpy as np

    if npz:
        np.savez(tmp_path / "export.npz", names=np.array(names), values=values)
        return tmp_path / "export.npz", None
    np.save(tmp_path / "export.npy", values)
    np.save(tmp_path / "names.npy", np.array(names))
    return tmp_path / "export.npy", tmp_path / "names.npy"


def test_replace_reads_the_new_export_with_its_own_names(live, tmp_path):
    import numpy as np

    from capture.rigs import builtin

    ws, take = live
    rig = builtin("faceshift51")
    rng = np.random.default_rng(0)
    shuffled = list(reversed(rig.channels))  # the first export's columns in another order, named by its names file
    first, names = _matrix(tmp_path, shuffled, rng.uniform(0, 100, (90, rig.width)))
    a2f(ws, "attach-solver", str(take), str(first), "--channel-names", str(names), check=True)
    values = rng.uniform(0, 100, (90, rig.width))
    (tmp_path / "second").mkdir()
    second, _ = _matrix(tmp_path / "second", list(rig.channels), values, npz=True)  # its names inside
    a2f(ws, "attach-solver", str(take), str(second), "--replace", check=True)
    a2f(ws, "run", "import", check=True)
    got = np.array(pq.read_table(ws / "imported" / "M2" / "live1" / "blendshapes.parquet").column("values").to_pylist())
    jaw = rig.index("JawOpen")
    assert got[:, jaw] == pytest.approx(values[:, jaw], abs=1e-3)  # not another channel's values


@pytest.mark.parametrize("extra, message", [
    (("--rig", "arkit52"), "subset M2 is on rig faceshift51, not arkit52"),
    (("--channel-names", "UNKNOWN"), "extra channel 'tongue_out': not a channel of rig faceshift51"),
])
def test_export_that_disagrees_with_the_subsets_rig_is_refused(live, tmp_path, fixture_take, extra, message):
    import numpy as np

    from capture.rigs import builtin

    ws, take = live
    names = list(builtin("faceshift51").channels) + ["tongue_out"]
    export, names_file = _matrix(tmp_path, names, np.zeros((90, len(names))))
    if extra[0] == "--channel-names":
        extra = ("--channel-names", str(names_file))
    else:
        export = fixture_take / "solver.csv"
    before = {p.name: p.read_bytes() for p in take.iterdir()}
    proc = a2f(ws, "attach-solver", str(take), str(export), *extra)
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert {p.name: p.read_bytes() for p in take.iterdir()} == before


def test_attach_killed_before_its_swap_leaves_the_take_as_it_was(tmp_path):
    """A rig of its own: rig.json, names file and session.json change together or not at all."""
    import os
    import subprocess
    import sys

    from tests.conftest import REPO
    from tests.rig_takes import NAMES, write_take as write_rig_take

    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    values, names, audio = write_rig_take(tmp_path / "a", 0, seconds=3)
    a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
        "--subset", "T1", "--take", "a", "--fps", "30", "--rig", "toy6", check=True)
    take = ws / "raw" / "T1" / "a"
    before = {p.name: p.read_bytes() for p in take.iterdir()}
    other, other_names, _ = write_rig_take(tmp_path / "b", 1, seconds=3, names=list(reversed(NAMES)))
    env = dict(os.environ, PYTHONPATH=str(REPO), A2F_KILL_AT="attach:1")
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), "attach-solver", str(take), str(other),
                           "--channel-names", str(other_names), "--replace"], env=env, start_new_session=True,
                          capture_output=True, timeout=120)
    assert proc.returncode == -9, proc.stderr
    assert {p.name: p.read_bytes() for p in take.iterdir()} == before


def _set_import(ws, body):
    (ws / "params.yaml").write_text((ws / "params.yaml").read_text() + f"\nimport:\n{body}\n")


def test_workspace_import_gap_lets_through_an_export_the_default_refuses(live, fixture_take, tmp_path):
    ws, take = live
    original = pd.read_csv(fixture_take / "solver.csv")
    short = tmp_path / "short.csv"
    original.iloc[:15].to_csv(short, index=False)  # half a second of a 7.6 s audio: 7.1 s apart
    refused = a2f(ws, "attach-solver", str(take), str(short), "--clock", "capture")
    assert refused.returncode == 2 and "import.max_duration_gap_s" in refused.stderr, refused.stderr
    _set_import(ws, "  max_duration_gap_s: 8")
    proc = a2f(ws, "attach-solver", str(take), str(short), "--clock", "capture")
    assert proc.returncode == 0, proc.stderr


def test_export_over_the_workspace_max_bytes_is_refused_and_nothing_is_kept(live, fixture_take):
    ws, take = live
    export = fixture_take / "solver.csv"
    _set_import(ws, f"  max_bytes: {export.stat().st_size - 1}")
    before = {p.name: p.read_bytes() for p in take.iterdir()}
    beside = sorted(p.name for p in take.parent.iterdir())
    proc = a2f(ws, "attach-solver", str(take), str(export), "--clock", "capture")
    assert proc.returncode == 2 and f"{export}: more than import.max_bytes" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in take.iterdir()} == before
    assert sorted(p.name for p in take.parent.iterdir()) == beside


def _half_rate(fixture_take, tmp_path):
    """The fixture's export at every other frame (its own rate, off the take's 30 fps) and the rate its timestamps give."""
    import numpy as np

    half = pd.read_csv(fixture_take / "solver.csv").iloc[::2]
    export = tmp_path / "half_rate.csv"
    half.to_csv(export, index=False)
    return export, round(float(1 / np.median(np.diff(half["timestamp"].to_numpy()))), 3)


def test_fps_far_from_a_timestamped_exports_rate_is_refused_naming_both(live, fixture_take, tmp_path):
    ws, take = live
    export, estimate = _half_rate(fixture_take, tmp_path)
    before = {p.name: p.read_bytes() for p in take.iterdir()}
    beside = sorted(p.name for p in take.parent.iterdir())
    proc = a2f(ws, "attach-solver", str(take), str(export), "--clock", "capture", "--fps", "30")
    assert proc.returncode == 2 and proc.stderr.splitlines() == [
        f"a2f: error: {export}: --fps 30, but its timestamps give {estimate:g} fps (more than 2% apart): "
        "leave --fps out for a timestamped export"], proc.stderr
    assert {p.name: p.read_bytes() for p in take.iterdir()} == before
    assert sorted(p.name for p in take.parent.iterdir()) == beside


@pytest.mark.parametrize("within", [None, 1.015, 0.985])
def test_a_timestamped_export_with_fps_records_its_timestamps_rate(live, fixture_take, tmp_path, within):
    ws, take = live
    export, estimate = _half_rate(fixture_take, tmp_path)
    extra = () if within is None else ("--fps", f"{estimate * within:.3f}")
    proc = a2f(ws, "attach-solver", str(take), str(export), "--clock", "capture", *extra)
    assert proc.returncode == 0, proc.stderr
    stored = json.loads((take / "session.json").read_text())["fps"]
    assert estimate != 30 and stored == (30.0 if within is None else estimate)  # no --fps: the take's own rate


@pytest.mark.parametrize("fps, stored", [("25", 25.0), (None, 30.0)])  # 30: the take's own
def test_a_matrix_export_keeps_its_fps(live, tmp_path, fps, stored):
    import numpy as np

    from capture.rigs import builtin

    ws, take = live
    rig = builtin("faceshift51")
    export, names = _matrix(tmp_path, list(rig.channels), np.random.default_rng(1).uniform(0, 100, (180, rig.width)))
    extra = () if fps is None else ("--fps", fps)
    proc = a2f(ws, "attach-solver", str(take), str(export), "--channel-names", str(names), *extra)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((take / "session.json").read_text())["fps"] == stored
    a2f(ws, "run", "import", check=True)
    times = pq.read_table(ws / "imported" / "M2" / "live1" / "blendshapes.parquet").column("time").to_numpy()
    assert np.diff(times) == pytest.approx(1 / stored, abs=1e-5)
