"""A workspace of external takes on a rig of its own: add-take to reports/ with no params.yaml edit, names kept end to end."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from capture.rigs import make
from dataset.ingest.importer import read_export
from tests.conftest import a2f
from tests.rig_takes import NAMES, write_take
from training import checkpoint as ckpt


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("custom")
    root = tmp / "ws"
    a2f(tmp, "init", str(root), "--no-simulator", check=True)
    for i in range(4):
        values, names, audio = write_take(tmp / f"src{i}", i)
        a2f(root, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
            "--subset", "T1", "--rig", "toy6", "--fps", "30", "--mouth", "jaw_drop", "--take", f"t{i}", check=True)
    a2f(root, "run", "-j", "2", check=True, timeout=900)
    return root


def test_every_actor_found_trains_and_is_reported(ws):
    assert sorted(p.name for p in (ws / "models" / "T1").iterdir()) == ["bilstm_attn_32", "hmm", "lstm_32", "mean_pose", "ridge"]
    report = json.loads((ws / "reports" / "rmse.json").read_text())
    assert report["models"] == {} and set(report["real"]) == {"bilstm_attn_32", "hmm", "lstm_32", "mean_pose", "ridge"}
    assert all("T1" in row for row in report["real"].values())
    md = (ws / "reports" / "rmse.md").read_text()
    assert "## Real speech" in md and "| Algorithm | Mean | T1 |" in md and "channels that move" in md
    assert (ws / "reports" / "curves_T1.png").stat().st_size > 5000
    align = json.loads(next((ws / "aligned" / "T1").glob("*/align_report.json")).read_text())
    assert align["mouth_channels"] == ["jaw_drop"] and not align["corrected"]  # checked, never shifted: frames count from the audio


def test_rig_names_round_trip_to_shards_model_csv_and_onnx(ws, tmp_path):
    manifest = json.loads((ws / "shards" / "_manifest.json").read_text())
    assert manifest["subsets"]["T1"]["rig"] == "toy6" and manifest["rigs"]["toy6"]["channels"] == NAMES
    best = ws / "models" / "T1" / "bilstm_attn_32" / "best.pt"
    state = ckpt.load(best)
    assert state["rig"]["channels"] == NAMES and state["features"]["n_mfcc"] == 13
    audio = next((ws / "raw" / "T1").glob("t0/audio.wav"))
    out = tmp_path / "anim.csv"
    a2f(ws, "infer", str(audio), "--checkpoint", str(best), "-o", str(out), "--format", "csv", check=True)
    with open(out, newline="") as fh:
        assert next(csv.reader(fh)) == NAMES
    table, report = read_export(out, rig=make("toy6", NAMES), fps=30)
    assert report.format == "matrix" and report.channels_present == NAMES and table.num_rows == 240
    fs = tmp_path / "anim-fs.csv"
    a2f(ws, "infer", str(audio), "--checkpoint", str(best), "-o", str(fs), "--format", "faceshift", check=True)
    assert fs.read_text().splitlines()[0].endswith(",".join(NAMES))
    onnx_path = tmp_path / "m.onnx"
    a2f(ws, "export", "--checkpoint", str(best), "-o", str(onnx_path), check=True, timeout=300)
    import onnx
    import onnxruntime as ort

    meta = {p.key: p.value for p in onnx.load(str(onnx_path)).metadata_props}
    assert json.loads(meta["a2f.channels"]) == NAMES and meta["a2f.rig"] == "toy6"
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    window = ckpt.load(best)["features"]["window_frames"]  # the profile's window (the demo's 16), as the model reads
    got = sess.run(None, {"windows": np.zeros((2, window, 39), np.float32)})[0]
    assert got.shape == (2, len(NAMES))


def test_livelink_output_needs_arkit_channels(ws, tmp_path):
    best = ws / "models" / "T1" / "bilstm_attn_32" / "best.pt"
    audio = next((ws / "raw" / "T1").glob("t0/audio.wav"))
    proc = a2f(ws, "infer", str(audio), "--checkpoint", str(best), "-o", str(tmp_path / "x.csv"), "--format", "livelink")
    assert proc.returncode == 2 and "shares no channel with ARKit" in proc.stderr and not (tmp_path / "x.csv").exists()
