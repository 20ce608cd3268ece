"""Alignment: the exact 30 FPS grid, gaps, drift, and the offset check against truth.json."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from capture.sim.export import write_take
from capture.sim.faults import FaultConfig
from capture.sim.performer import perform
from dataset.sync import timing as sync
from dataset.sync.align import AlignOptions, align_take
from dataset.ingest.importer import read_export


def _take(tmp_path, subset, index, seconds, seed, faults=None):
    raw, imp = tmp_path / f"raw{subset}{index}", tmp_path / f"imp{subset}{index}"
    raw.mkdir()
    imp.mkdir()
    take = perform(subset, index, seconds, seed, faults or FaultConfig())
    write_take(take, raw)
    table, _ = read_export(raw / "solver.csv")
    pq.write_table(table, imp / "blendshapes.parquet")
    return take, raw, imp


def test_grid_is_exact_30fps_and_audio_is_1470_samples_per_frame(tmp_path):
    _, raw, imp = _take(tmp_path, "F1", 0, 10.0, 1)
    table, audio, report = align_take(raw, imp, AlignOptions())
    t = table.column("time").to_numpy()
    assert np.allclose(np.diff(t), 1 / 30, atol=1e-9)
    assert len(audio) == table.num_rows * 1470 == report.frames * 1470


def test_offsets_recovered_within_one_frame_and_drift_does_not_accumulate(tmp_path):
    hits_start, hits_end = [], []
    for i in range(12):
        subset = ("F1", "F2", "F3", "F4", "M1", "M2")[i % 6]
        take, raw, imp = _take(tmp_path, subset, i, 60.0, 21)
        _, _, report = align_take(raw, imp, AlignOptions())
        truth = json.loads((raw / "truth.json").read_text())
        err0 = report.audio_first_sample - truth["audio_first_sample_true"]
        true_rate = 48000 * (1 + truth["faults"]["audio_drift_ppm"] * 1e-6)
        err_end = err0 + len(take.audio) * (1 / report.audio_rate_fitted - 1 / true_rate)
        hits_start.append(abs(err0) < 1 / 30)
        hits_end.append(abs(err_end) < 1 / 30)
        assert abs(report.audio_drift_ppm - truth["faults"]["audio_drift_ppm"]) < 3
    assert np.mean(hits_start) >= 0.95 and np.mean(hits_end) >= 0.95, (hits_start, hits_end)


def test_without_correction_the_host_stamp_error_remains(tmp_path):
    _, raw, imp = _take(tmp_path, "M1", 5, 30.0, 8)
    _, _, report = align_take(raw, imp, AlignOptions(correct=False))
    truth = json.loads((raw / "truth.json").read_text())
    assert not report.corrected
    assert report.audio_first_sample - truth["audio_first_sample_true"] == pytest.approx(
        truth["faults"]["reported_offset_error_s"], abs=0.002)


def test_short_gaps_are_interpolated_long_ones_masked():
    t = np.arange(100) / 30.0
    values = np.tile(np.linspace(0, 99, 100)[:, None], (1, 51)).astype(np.float32)
    ok = np.ones(100, bool)
    ok[10:13] = False  # 3 lost frames: bridged
    ok[50:60] = False  # 10: masked
    g = sync.to_grid(t, values, ok, t, max_gap_frames=3)
    assert g.valid[10:13].all() and g.interpolated[10:13].all()
    assert np.allclose(g.values[11, 0], 11, atol=1e-4)
    assert not g.valid[50:60].any() and g.valid[61]


def test_60fps_source_becomes_30fps():
    t = np.arange(600) / 60.0
    values = np.tile(np.sin(t)[:, None], (1, 51)).astype(np.float32)
    grid_t = sync.grid(t[0], t[-1])
    g = sync.to_grid(t, values, np.ones(600, bool), grid_t, 3)
    assert len(grid_t) == 300 and g.valid[1:-1].all()
    assert np.allclose(g.values[1:-1, 0], np.sin(grid_t[1:-1]), atol=2e-3)


def test_clock_fit_ignores_late_callbacks():
    rng = np.random.default_rng(0)
    samples = np.arange(0, 48000 * 60, 1024)
    rate = 48000 * (1 + 80e-6)
    times = 100.0 + samples / rate + np.abs(rng.normal(0, 0.002, len(samples)))
    a0, fitted = sync.fit_clock(samples, times)
    assert abs(fitted / rate - 1) < 2e-6 and abs(a0 - 100.0) < 0.001


def test_audio_level_tells_speech_from_a_dead_or_muted_microphone(tmp_path):
    from dataset.sync.levels import audio_levels

    _, raw, imp = _take(tmp_path, "F2", 1, 10.0, 3)
    _, placed, report = align_take(raw, imp, AlignOptions())
    assert -20 < report.audio_level_dbfs < -10 and report.audio_peak_dbfs < 0.5 and report.audio_active_fraction > 0.6
    assert audio_levels(placed) == {k: getattr(report, k) for k in ("audio_level_dbfs", "audio_peak_dbfs",
                                                                    "audio_active_fraction")}
    zeros = audio_levels(np.zeros_like(placed))
    assert zeros == {"audio_level_dbfs": -120.0, "audio_peak_dbfs": -120.0, "audio_active_fraction": 0.0}
    json.dumps(zeros, allow_nan=False)  # finite: no -inf in a report
    hiss = audio_levels(np.random.default_rng(0).normal(0, 12 / 32768, len(placed)).astype(np.float32))
    assert -70 < hiss["audio_level_dbfs"] < -67 and hiss["audio_active_fraction"] == 0.0  # under the -60 dBFS floor
    clicks = np.zeros_like(placed)
    clicks[:: 44100 * 2] = 0.9  # a dead line's pops: loud samples, no loud frames
    assert audio_levels(clicks)["audio_level_dbfs"] == -120.0 and audio_levels(clicks)["audio_peak_dbfs"] == -0.9


def test_silent_audio_gives_no_offset_estimate_at_all():
    t = np.arange(300) / 30.0
    mouth = np.clip(np.sin(2 * np.pi * 1.3 * t), 0, None)
    est = sync.estimate_offset(np.zeros(300 * 1470, np.float32), mouth, np.ones(300, bool), 0.012, 0.5)
    assert (est.peak_r, est.z_score, est.confident) == (0.0, 0.0, False)  # not a rounding residue's correlation
