"""The synthetic performer: real speech, a face that follows it, and faults exactly as truth.json says."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from capture import channels as C
from capture import wav
from capture.session import Session
from capture.sim.export import write_take
from capture.sim.faults import FaultConfig
from capture.sim.performer import perform


@pytest.fixture(scope="module")
def take_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("take")
    take = perform("F2", 3, 30.0, seed=7, faults=FaultConfig(dropouts_per_minute=16))
    write_take(take, folder)
    return folder, take


def test_same_seed_same_take():
    a = perform("M1", 0, 8.0, seed=3, faults=FaultConfig())
    b = perform("M1", 0, 8.0, seed=3, faults=FaultConfig())
    assert np.array_equal(a.audio, b.audio) and np.array_equal(a.solver_values, b.solver_values)
    c = perform("M1", 0, 8.0, seed=4, faults=FaultConfig())
    assert not np.array_equal(a.solver_values[:50], c.solver_values[:50])


def test_dropped_frames_are_absent_from_the_export(take_dir):
    folder, take = take_dir
    truth = json.loads((folder / "truth.json").read_text())
    solver = pd.read_csv(folder / "solver.csv")
    dropped = truth["faults"]["dropped_frames"]
    assert dropped and not set(dropped) & set(solver["frame"])
    session = Session.read(folder)
    assert session.counts.dropped_frames == len(dropped)
    assert session.counts.frames == len(take.clean) - len(dropped)


def test_solver_dropouts_are_missing_rows_or_lost_tracking(take_dir):
    folder, _ = take_dir
    truth = json.loads((folder / "truth.json").read_text())
    solver = pd.read_csv(folder / "solver.csv").set_index("frame")
    dropped = set(truth["faults"]["dropped_frames"])
    kinds = set()
    for first, last, kind in truth["faults"]["dropouts"]:
        frames = [f for f in range(first, last + 1) if f not in dropped]
        kinds.add(kind)
        if kind == "missing":
            assert not solver.index.isin(frames).any()
        else:
            assert (solver.loc[frames, "tracking"] == 0).all()
    assert kinds == {"missing", "lost"}
    assert set(solver["tracking"].unique()) <= {0, 1}


def test_f_sets_export_lower_face_only_on_the_0_100_scale(take_dir):
    folder, _ = take_dir
    solver = pd.read_csv(folder / "solver.csv")
    lower = C.region_names("lower")
    assert list(solver.columns) == ["timestamp", "frame", "tracking", *C.HEAD_POSE, *lower]
    values = solver[lower].to_numpy()
    assert values.min() >= 0 and values.max() <= 100 and values[:, lower.index("JawOpen")].max() > 30


def test_m_sets_export_the_whole_face(tmp_path):
    take = perform("M2", 0, 6.0, seed=1, faults=FaultConfig())
    write_take(take, tmp_path)
    cols = pd.read_csv(tmp_path / "solver.csv", nrows=1).columns
    assert list(cols[9:]) == C.names()
    assert Session.read(tmp_path).face_region == "full"


def _envelope(audio: np.ndarray, rate: int, times: np.ndarray) -> np.ndarray:
    half = int(rate / 60)
    idx = (times * rate).astype(int)
    return np.array([np.sqrt(np.mean(audio[max(0, i - half):i + half] ** 2)) if 0 <= i < len(audio) else 0 for i in idx])


def test_audio_is_placed_where_truth_says(take_dir):
    folder, take = take_dir
    truth = json.loads((folder / "truth.json").read_text())
    audio, rate = wav.read(folder / "audio.wav")
    drift = 1 + truth["faults"]["audio_drift_ppm"] * 1e-6
    frames_t = take.frame_time  # capture clock of delivered frames
    jaw = take.clean[take.frame_seq, C.index_of("JawOpen")]
    best = None
    for lag in range(-15, 16):  # frames
        sample_t = (frames_t + lag / 30 - truth["audio_first_sample_true"]) * drift
        env = _envelope(audio[:, 0], rate, sample_t)
        r = np.corrcoef(env, jaw)[0, 1]
        best = max(best or (r, lag), (r, lag))
    r, lag = best
    assert r > 0.5 and abs(lag) <= 2, best  # the mouth leads the sound by about one frame
    assert abs(truth["faults"]["audio_offset_s"]) >= 0.05


def test_audio_clock_reveals_the_drift(take_dir):
    folder, _ = take_dir
    truth = json.loads((folder / "truth.json").read_text())
    clock = pd.read_csv(folder / "audio_clock.csv")
    slope = np.polyfit(clock["sample"], clock["time"], 1)[0]
    ppm = (1 / (slope * 48000) - 1) * 1e6
    assert abs(ppm - truth["faults"]["audio_drift_ppm"]) < 5


def test_session_never_states_the_true_offset(take_dir):
    folder, _ = take_dir
    truth = json.loads((folder / "truth.json").read_text())
    session = Session.read(folder)
    assert session.audio.first_sample_time == pytest.approx(truth["audio_first_sample_reported"], abs=1e-5)
    assert "offset" not in (folder / "session.json").read_text()


def test_perfect_rig_has_no_faults():
    take = perform("F1", 0, 6.0, seed=1, faults=FaultConfig.none())
    plan = take.plan
    assert plan.audio_offset_s == 0 and not plan.dropped_frames and not plan.dropouts and plan.audio_drift_ppm == 0
    assert len(take.solver_rows) == len(take.clean)


def test_unknown_fault_key_is_refused():
    with pytest.raises(ValueError, match="unknown key 'drfit'"):
        FaultConfig.from_params({"drfit": True})
