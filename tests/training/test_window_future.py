"""The training profile's window_future: a model reads windows with that many frames after its frame, records it in
its checkpoint, and infer, export and streaming use the model's own value; unset, everything is as it was."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from dataset.features.mfcc import FeatureParams
from dataset.shards.loader import load_takes, read_manifest
from tests.conftest import a2f
from tests.training.conftest import write_tiny_shards
from training import checkpoint as ckpt
from training.infer import Animator
from training.models.nets import build
from training.trainer import TrainConfig, train

TINY = dict(hidden=8, epochs=1, lr=1e-3, threads=1, max_runs_per_epoch=4)


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    """Tiny shards, their train and validation takes and the metadata training records."""
    root = write_tiny_shards(tmp_path_factory.mktemp("future") / "shards")
    m = read_manifest(root)
    meta = {"rig": m["rigs"]["faceshift51"], "features": m["features"]}
    return root, load_takes(root, ["F1", "F2"], "train"), load_takes(root, ["F1", "F2"], "validation"), meta


def test_unset_future_trains_the_centred_model_and_records_nothing_new(shards, tmp_path):
    _, tr, va, meta = shards
    plain = train(TrainConfig(model="bilstm_attn", window=16, **TINY), tr, va, tmp_path / "a", log=lambda _m: None, meta=meta)
    centred = train(TrainConfig(model="bilstm_attn", window=16, window_future=7, **TINY), tr, va, tmp_path / "b",
                    log=lambda _m: None, meta=meta)
    assert plain["weights_sha"] == centred["weights_sha"]  # 7 of 16 after the frame is the centred window
    state = ckpt.load(tmp_path / "a" / "best.pt")
    assert "window_future" not in state["config"] and "window_future" not in state["features"]  # written as before
    assert ckpt.load(tmp_path / "b" / "best.pt")["features"]["window_future"] == 7


def test_a_model_with_future_records_it_and_infers_with_its_own_windows(shards, tmp_path):
    _, tr, va, meta = shards
    train(TrainConfig(model="bilstm_attn", window=16, window_future=0, **TINY), tr, va, tmp_path, log=lambda _m: None,
          meta=meta)
    a = Animator.load(tmp_path / "best.pt")
    assert a.future == 0 and ckpt.load(tmp_path / "best.pt")["config"]["window_future"] == 0
    feats = tr[0].features
    padded = np.concatenate([np.repeat(feats[:1], 15, axis=0), feats])  # 15 frames before, none after
    x = torch.from_numpy(np.stack([padded[k:k + 16] for k in range(len(feats))]))
    with torch.no_grad():
        want = (a.net((x - a.mean) / a.std).clamp(0, 1) * 100).numpy()
    assert np.allclose(a.frames_from_features(feats), want, atol=1e-5)


@pytest.mark.parametrize("future", [None, 0, 5])
def test_lstm_reads_its_frames_row(future):
    torch.manual_seed(0)
    net = build("lstm", 4, 6, 3, window=16, future=future).eval()
    x = torch.randn(2, 16, 4)
    h, _ = net.lstm(x)
    row = 8 if future is None else 15 - future
    with torch.no_grad():
        assert torch.allclose(net(x), net.finish(net.head(h[:, row])))


@pytest.mark.parametrize("future", [None, 0, 12])
def test_attention_starts_focused_on_the_frames_row(future):
    net = build("bilstm_attn", 4, 6, 3, window=16, future=future)
    assert int(net.position.argmax()) == (8 if future is None else 15 - future)


def test_a_future_the_window_cannot_hold_is_one_line_from_train(shards, tmp_path):
    root, *_ = shards
    (tmp_path / "params.yaml").write_text("train: {profile: low, profiles: {low: {window: 16, window_future: 16}}}\n")
    proc = a2f(tmp_path, "train", "--shards", str(root), "--out", str(tmp_path / "m"), "--model", "bilstm_attn",
               "--hidden", "8", "--subsets", "F1,F2", "--epochs", "1")
    assert proc.returncode != 0 and "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "window_future 16: a window of 16 frames holds 0 to 15 frames after its own" in proc.stderr


def test_facegood_takes_a_future_within_its_own_window():
    from training.trainer import config

    assert config("facegood", None, {"window_future": 3}).window_future == 3
    with pytest.raises(ValueError, match=r"window_future 20: a window of 16 frames .* \(facegood's own window\)$"):
        config("facegood", None, {"window": 64, "window_future": 20})


def test_export_names_the_window_future(shards, tmp_path):
    pytest.importorskip("onnxruntime")
    import onnx

    _, tr, va, meta = shards
    train(TrainConfig(model="bilstm_attn", window=16, window_future=2, **TINY), tr, va, tmp_path, log=lambda _m: None,
          meta=meta)
    proc = a2f(tmp_path, "export", "--checkpoint", str(tmp_path / "best.pt"), "-o", str(tmp_path / "m.onnx"))
    assert proc.returncode == 0, proc.stderr
    props = {p.key: p.value for p in onnx.load(str(tmp_path / "m.onnx")).metadata_props}
    assert json.loads(props["a2f.features"]) == {"window_frames": 16, "dim": FeatureParams().dim, "input": "mfcc",
                                                 "window_future": 2}
