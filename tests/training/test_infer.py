"""Inference from audio: formats, streaming equals offline, ONNX parity."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dataset.ingest.importer import read_export
from tests.conftest import a2f
from training.infer import Animator, Streamer, infer_offline, load_audio_44k

LL = "data/livelink-neurosync/audio.wav"
SECONDS = 6.0
ARGS = ["--model", "bilstm_attn", "--hidden", "8", "--subsets", "F1,F2", "--epochs", "1", "--threads", "1",
        "--max-runs", "4"]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from tests.training.conftest import write_tiny_shards

    root = tmp_path_factory.mktemp("infer")
    shards = write_tiny_shards(root / "shards")
    a2f(root, "train", "--shards", str(shards), "--out", str(root / "m"), *ARGS, check=True, timeout=300)
    return root / "m" / "best.pt"


@pytest.fixture(scope="module")
def speech(tmp_path_factory):
    """Six seconds of eSpeak speech at 22.05 kHz: real speech without ../shared."""
    import soundfile as sf

    from capture.sim.speech import Espeak, Voice

    utt = Espeak().synth("The quick brown fox jumps over the lazy dog, then rests by the river bank.", Voice())
    audio = np.zeros(int(SECONDS * utt.rate), np.int16)
    audio[: min(len(audio), len(utt.audio))] = utt.audio[: len(audio)]
    path = tmp_path_factory.mktemp("speech") / "speech.wav"
    sf.write(path, audio, utt.rate, subtype="PCM_16")
    return path


def test_infer_writes_importable_faceshift_and_livelink_csv(checkpoint, speech, tmp_path):
    for fmt, fps in (("faceshift", 30), ("livelink", 60)):
        out = tmp_path / f"anim-{fmt}.csv"
        proc = a2f(tmp_path, "infer", str(speech), "--checkpoint", str(checkpoint), "-o", str(out), "--format", fmt)
        assert proc.returncode == 0, proc.stderr
        table, report = read_export(out)  # our own importer reads what we export
        assert report.format == fmt and abs(report.fps_estimate - fps) < 0.5
        assert table.num_rows == pytest.approx(SECONDS * fps, abs=3)


def test_infer_json(checkpoint, speech, tmp_path):
    out = tmp_path / "anim.json"
    a2f(tmp_path, "infer", str(speech), "--checkpoint", str(checkpoint), "-o", str(out), "--format", "json", check=True)
    doc = json.loads(out.read_text())
    assert doc["fps"] == 30 and len(doc["channels"]) == 51 and len(doc["frames"][0]) == 51


def test_streaming_equals_offline(checkpoint, speech):
    animator = Animator.load(checkpoint)
    audio = load_audio_44k(speech)
    offline = infer_offline(animator, audio)
    s = Streamer(animator)
    chunk = 2205  # 50 ms
    parts = [s.push(audio[i:i + chunk], final=i + chunk >= len(audio)) for i in range(0, len(audio), chunk)]
    streamed = np.concatenate([p for p in parts if len(p)])
    assert streamed.shape == offline.shape
    assert np.abs(streamed - offline).max() < 1e-3  # 0-100 units
    assert s.lookahead_frames / 30 == pytest.approx(1.2, abs=0.05)  # the window's 31 frames of future + the deltas' 4 + the analysis window's 1
    assert s.spectra == len(offline)  # features computed incrementally: each frame's spectrum once


@pytest.mark.parametrize("chunk", [100, 1470, 50_000])
def test_streaming_equals_offline_for_any_chunking_and_short_takes(checkpoint, speech, chunk):
    animator = Animator.load(checkpoint)
    audio = load_audio_44k(speech)
    for take in (audio, audio[: 1470 * 5]):  # a whole take, and one shorter than the deltas' width
        offline = infer_offline(animator, take)
        s = Streamer(animator)
        parts = [s.push(take[i:i + chunk], final=i + chunk >= len(take)) for i in range(0, len(take), chunk)]
        streamed = np.concatenate([p for p in parts if len(p)])
        assert streamed.shape == offline.shape and np.abs(streamed - offline).max() < 1e-3


def test_onnx_export_matches_pytorch(checkpoint, tmp_path):
    pytest.importorskip("onnxruntime")
    out = tmp_path / "model.onnx"
    proc = a2f(tmp_path, "export", "--checkpoint", str(checkpoint), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 1000 and "matches PyTorch within" in proc.stdout


def test_bad_checkpoint_is_one_line(tmp_path, speech):
    bad = tmp_path / "x.pt"
    bad.write_bytes(b"not a checkpoint")
    proc = a2f(tmp_path, "infer", str(speech), "--checkpoint", str(bad), "-o", str(tmp_path / "o.csv"))
    assert proc.returncode == 2 and "not a readable a2f checkpoint" in proc.stderr and "Traceback" not in proc.stderr


def test_livelink_header_is_the_apps_own(checkpoint, shared, tmp_path):
    """Readers in the field take Live Link columns by position: our header must be a real export's, byte for byte."""
    out = tmp_path / "anim.csv"
    a2f(tmp_path, "infer", str(shared / LL), "--checkpoint", str(checkpoint), "-o", str(out), "--format", "livelink",
        check=True)
    real = (shared / "data/livelink-neurosync/testset.csv").read_bytes().split(b"\n", 1)[0].rstrip(b"\r")
    ours = out.read_bytes().split(b"\n", 1)[0]
    assert ours == real
    row = out.read_text().splitlines()[1].split(",")
    assert len(row) == len(ours.split(b",")) and row[1] == "61"


def test_bf16_precision_stays_close_to_fp32_or_falls_back_in_one_line(checkpoint, speech, tmp_path):
    """Where this CPU runs a bf16 LSTM, bf16 stays close to fp32; where it cannot (AVX2 only), fp32 is run and one line says so."""
    import torch

    from training.infer import bf16_unsupported

    why = bf16_unsupported("cpu")
    if torch.backends.mkldnn.is_available():  # the probe agrees with oneDNN's own check of the CPU
        assert (why is None) == torch.ops.mkldnn._is_mkldnn_bf16_supported()
    animator = Animator.load(checkpoint)
    audio = load_audio_44k(speech)
    fp32 = infer_offline(animator, audio)
    note = animator.use_precision("bf16")
    bf16 = infer_offline(animator, audio)
    out = tmp_path / "anim.csv"
    proc = a2f(tmp_path, "infer", str(speech), "--checkpoint", str(checkpoint), "-o", str(out), "--precision", "bf16")
    assert proc.returncode == 0 and out.is_file() and "Traceback" not in proc.stderr, proc.stderr
    if why is None:
        assert note is None and animator.precision == "bf16" and proc.stderr.strip() == ""
        assert bf16.dtype == np.float32 and np.abs(bf16 - fp32).max() < 1.0  # 0-100 units
    else:
        assert animator.precision == "fp32" and np.array_equal(bf16, fp32)
        assert len(proc.stderr.strip().splitlines()) == 1 and "running fp32 instead" in proc.stderr and "AVX-512" in proc.stderr
