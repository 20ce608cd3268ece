"""The FACEGOOD-style LPC + CNN baseline: it trains on the shards' lpc column, infers from a wav, exports, and says
in one line when the shards have no lpc column."""

from __future__ import annotations

import json

import numpy as np
import pytest
import soundfile as sf
import torch

from capture.rigs import builtin
from dataset.shards.loader import load_takes
from dataset.features.lpc import LPC_DIM, WINDOW_FRAMES, lpc_frames
from tests.training.conftest import write_tiny_shards
from training import checkpoint as ckpt
from training.evaluate import load_model
from training.inputs import MissingInput
from training.tables import label, row_order
from training.items import parse_item
from training.models.facegood import FacegoodNet
from training.stage import fit_item
from training.trainer import config

SETTINGS = {"epochs": 5, "lr": 2e-3, "batch_runs": 1, "run_length": 10, "patience": 10, "threads": 1, "window": 64}


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """One tiny facegood fit (one subset, a take of 80 frames each to train, validate and test) shared by the tests
    below: the net costs about 180 M multiply-adds a window to train, so the takes are short."""
    root = tmp_path_factory.mktemp("fg")
    shards = write_tiny_shards(root / "shards", subsets=("F1",), frames=80, lpc=True,
                               takes_per_split=(("train", 1), ("validation", 1), ("test", 1)))
    out = root / "F" / "facegood"
    out.mkdir(parents=True)
    summary = fit_item("F/facegood", shards, out, SETTINGS, log=lambda _m: None)
    return shards, out, summary


def test_the_net_folds_a_64_by_32_lpc_window_to_the_rigs_channels():
    net = FacegoodNet(n_out=7)
    assert net(torch.zeros(3, WINDOW_FRAMES, LPC_DIM)).shape == (3, 7)
    convs = [m for m in net.convs if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [72, 108, 162, 243, 256, 256, 256, 256, 256, 256]
    assert net.dense.out_features == 150


def test_facegood_names_parse_and_keep_their_own_window():
    assert parse_item("F/facegood") == ("F", "facegood", None) and parse_item("F/facegood_64")[2] == 64
    cfg = config("facegood", None, {"window": 64})
    assert (cfg.hidden, cfg.window) == (150, 16)  # the profile's window is for the MFCC networks
    assert label("facegood") == "FACEGOOD" and row_order(["bilstm_attn_32", "facegood", "lstm_32"])[1] == "facegood"


def test_a_tiny_fit_lowers_its_loss_and_predicts_the_rigs_width(fitted):
    shards, out, summary = fitted
    record = ckpt.load(out / "best.pt")
    train_loss = record["history"]["train"]
    assert summary["model"] == "facegood" and train_loss[-1] < 0.7 * train_loss[0]
    assert record["features"]["window_frames"] == 16 and record["feat_mean"].shape == (LPC_DIM,)
    test = load_takes(shards, ["F1"], "test")
    preds = load_model(out, builtin("faceshift51")).predict(test)
    assert preds[0].shape == (80, 51) and np.isfinite(preds[0]).all() and preds[0].std(axis=0).max() > 0


def test_inference_from_a_wav_reads_lpc_and_streaming_is_refused(fitted, tmp_path):
    from training.infer import Animator, Streamer, infer_offline, load_audio_44k

    _, out, _ = fitted
    t = np.arange(16000 * 2) / 16000
    sf.write(tmp_path / "speech.wav", (0.3 * np.sin(2 * np.pi * 180 * t) * (1 + np.sin(2 * np.pi * 3 * t))).astype(np.float32),
             16000)
    animator = Animator.load(out / "best.pt")
    audio = load_audio_44k(tmp_path / "speech.wav")
    values = infer_offline(animator, audio)
    assert values.shape == (60, 51) and 0 <= values.min() and values.max() <= 100
    assert np.allclose(values, animator.frames_from_features(lpc_frames(audio, 60)))
    with pytest.raises(ValueError, match=r"^streaming computes MFCC features; a facegood model reads lpc"):
        Streamer(animator)


def test_a_facegood_checkpoint_exports_to_onnx(fitted, tmp_path):
    from training.export import export

    _, out, _ = fitted
    assert export(out / "best.pt", tmp_path / "fg.onnx") < 1e-4


def test_shards_without_the_lpc_column_give_one_line_naming_them_and_the_param(tmp_path):
    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",), frames=60)
    (tmp_path / "out").mkdir()
    with pytest.raises(MissingInput) as err:
        fit_item("F/facegood", shards, tmp_path / "out", SETTINGS)
    assert str(err.value) == (f"{shards}: no lpc column in take F1/train-0 and 2 more, which a facegood model reads; "
                              f"set features.lpc: true in params.yaml and rerun features")


def test_the_report_lists_facegood_beside_the_other_kinds(fitted):
    from training.evaluate import evaluate
    from training.report import markdown

    shards, out, _ = fitted
    report, _ = evaluate(shards, out.parent.parent)
    score = report["models"]["facegood"]["F1"]
    assert 0 < score < 1 and report["table1"]["facegood"]["F1"] == score
    assert f"| FACEGOOD | **{score:.4f}** | **{score:.4f}** |" in markdown(report)  # alone: the best of its columns


def test_a2f_train_fits_a_facegood_network_on_the_lpc_column(tmp_path):
    from tests.conftest import a2f

    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",), lpc=True)
    out = tmp_path / "fg"
    proc = a2f(tmp_path, "train", "--shards", str(shards), "--subsets", "F1", "--model", "facegood", "--hidden", "16",
               "--epochs", "1", "--threads", "1", "--max-runs", "2", "--out", str(out), check=True, timeout=300)
    saved = ckpt.load(out / "best.pt")
    assert saved["kind"] == "facegood" and saved["config"]["window"] == 16 and saved["feat_mean"].shape == (128,)
    assert json.loads(proc.stdout.strip().splitlines()[-1])["epochs"] == 1
