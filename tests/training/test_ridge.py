"""The ridge baseline: its window stacking and solve, its regularisation chosen by folds of takes, scored like any model."""

from __future__ import annotations

import json

import numpy as np

from capture.rigs import builtin
from dataset.shards.loader import load_takes
from training.evaluate import load_model
from training.models.ridge import ALPHAS, solve, stack
from training.stage import fit_item
from training.trainer import rmse


def test_stacking_repeats_the_edges_and_keeps_frame_order():
    x = np.arange(5, dtype=float)[:, None]
    s = stack(x, 1)
    assert s.tolist() == [[0, 0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 4], [3, 4, 4]]


def test_a_tiny_penalty_gives_least_squares_and_a_large_one_the_mean():
    rng = np.random.default_rng(0)
    x = rng.normal(0, 1, (200, 5))
    y = x @ rng.normal(0, 1, (5, 3)) + 0.5
    w, b = solve(x, y, 1e-9)
    assert np.allclose(x @ w + b, y, atol=1e-6)
    w, b = solve(x, y, 1e12)
    assert np.allclose(x @ w + b, y.mean(axis=0), atol=1e-3)


def test_ridge_item_fits_its_folds_and_scores_as_a_model(tiny_shards, tmp_path):
    out = tmp_path / "F" / "ridge"
    out.mkdir(parents=True)
    summary = fit_item("F/ridge", tiny_shards, out, {"ridge": {"context": 3, "folds": 3}})
    assert summary["alpha"] in ALPHAS and len(summary["folds"]) == 3
    assert sorted(t for f in summary["folds"] for t in f) == sorted(summary["fitted_on"])  # folds of the training takes only
    test = load_takes(tiny_shards, ["F1", "F2"], "test")
    model = load_model(out, builtin("faceshift51"))
    train = load_takes(tiny_shards, ["F1", "F2"], "train")
    mean = np.concatenate([t.targets[t.valid] for t in train]).mean(axis=0) / 100
    base = rmse([np.tile(mean, (len(t.valid), 1)) for t in test], test)
    assert rmse(model.predict(test), test) < base  # each tiny take maps features its own way: a small gain
    assert json.loads((out / "summary.json").read_text())["model"] == "ridge"


def test_ridge_on_real_facegood_speech_beats_the_mean_pose_by_a_tenth(tmp_path, shared):
    from tests.conftest import a2f

    fg, root = shared / "data" / "facegood-1114", tmp_path / "ws"
    a2f(tmp_path, "init", str(root), "--no-simulator", check=True)
    for n in (1, 2, 3, 4, 5):
        a2f(root, "add-take", "--solver", str(fg / "bs_value" / f"bs_value_1114_2_0{n}.npy"), "--channel-names",
            str(fg / "bs_name.npy"), "--rig", "facegood116", "--mouth", "mouth_suck_dl", "--fps", "30",
            "--audio", str(fg / "wav" / f"1114_2_0{n}.wav"), "--subset", "FG", "--take", f"1114_2_0{n}", check=True)
    a2f(root, "run", "shard", check=True, timeout=600)
    out = tmp_path / "FG" / "ridge"
    out.mkdir(parents=True)
    summary = fit_item("FG/ridge", root / "shards", out, {"refit": True, "ridge": {"context": 10, "folds": 4}})
    assert len(summary["folds"]) == 4 and "FG/1114_2_01" not in summary["fitted_on"]  # 2_01 is the test take
    test = load_takes(root / "shards", ["FG"], "test")
    fitted = load_takes(root / "shards", ["FG"], "train") + load_takes(root / "shards", ["FG"], "validation")
    mean = np.concatenate([t.targets[t.valid] for t in fitted]).mean(axis=0) / 100
    base = rmse([np.tile(mean, (len(t.valid), 1)) for t in test], test)
    model = load_model(out, load_takes_rig(root))
    assert 1 - rmse(model.predict(test), test) / base > 0.10  # measured: 12.1 %
    _real_preview_shows_it(root, test[0], model, tmp_path)


def _real_preview_shows_it(root, take, model, tmp_path):
    """The side-by-side preview of a real held-out take on its own rig: frames of the take, with its audio."""
    import subprocess

    import imageio_ffmpeg

    from training.preview_real import H, W, preview_real

    kept = {"FG": {"take": take, "rig": model.rig, "preds": {"ridge": model.predict([take])[0]}}}
    path = preview_real(kept, {"real": {"ridge": {"FG": 0.04}, "mean_pose": {"FG": 0.05}}}, root / "aligned", tmp_path, seconds=2.0)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = sum(1 for _ in reader)
    assert meta["size"] == (W, H) and frames == 60  # 2 s at 30 FPS
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(path)], capture_output=True, text=True)
    assert "Audio: aac" in probe.stderr  # the take's own audio, muxed


def load_takes_rig(root):
    from capture.rigs import Rig
    from dataset.shards.loader import read_manifest

    manifest = read_manifest(root / "shards")
    return Rig.from_dict(manifest["rigs"]["facegood116"], "shards manifest")
