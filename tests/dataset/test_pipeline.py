"""The dataset stages in a real workspace: simulated takes and an external take of a rig of its own, to readable shards
(no real data needed; the real Live Link capture has its own module)."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest
import torch
from torch.utils.data import DataLoader

from dataset.shards.loader import ContiguousRuns, FrameWindows, collate_batch, load_takes
from dataset.shards.stage import MANIFEST
from tests.conftest import a2f
from tests.rig_takes import write_take

TAKES = "capture.takes=[F1/sim-000, F1/sim-001, F1/sim-002, M1/sim-000, M1/sim-001, M1/sim-002]"


def add_external(root, take: str, seed: int) -> None:
    """Register a synthetic take of the 6-channel toy rig as subset X1 (a DCC export: names, matrix, audio)."""
    values, names, audio = write_take(root.parent / f"export-{take}", seed)
    a2f(root, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
        "--subset", "X1", "--rig", "toy6", "--fps", "30", "--mouth", "jaw_drop", "--take", take, check=True)


# 12 s takes are too short for a confident sync check (z < 4), so that gate is off here, as declared data
SETS = ["--set", TAKES, "--set", "capture.take_seconds=12", "--set", "capture.video=none", "--set", "qa.min_offset_z=null"]


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    root = tmp_path_factory.mktemp("dataset") / "ws"
    a2f(root.parent, "init", str(root), check=True)
    add_external(root, "ext", 1)
    a2f(root, "run", "shard", "-j", "2", *SETS, check=True, timeout=600)
    return root




def test_every_take_becomes_rows_of_the_hive_dataset(ws):
    manifest = json.loads((ws / "shards" / MANIFEST).read_text())
    assert manifest["feature_dim"] == 39 and manifest["features"]["n_mfcc"] == 13
    takes = sorted(t for sub in manifest["splits"].values() for lst in sub.values() for t in lst)
    assert takes == ["F1/sim-000", "F1/sim-001", "F1/sim-002", "M1/sim-000", "M1/sim-001", "M1/sim-002", "X1/ext"]
    assert {"train", "validation", "test"} == set(manifest["splits"]["F1"])  # 3 takes: every split gets one
    for rel, info in manifest["files"].items():
        path = ws / "shards" / rel
        assert rel.startswith("subset=") and "/split=" in rel and path.name == f"take={info['take'].split('/')[1]}.parquet"
        assert hashlib.sha256(path.read_bytes()).hexdigest() == info["sha256"]


def test_shards_read_with_pandas_and_pyarrow(ws):
    frame = pd.read_parquet(ws / "shards")
    table = ds.dataset(ws / "shards", format="parquet", partitioning="hive").to_table()
    manifest = json.loads((ws / "shards" / MANIFEST).read_text())
    total = sum(sum(v.values()) for v in manifest["rows"].values())
    assert len(frame) == table.num_rows == total
    assert len(frame["mfcc"].iloc[0]) == 39 and len(frame["blendshapes"].iloc[0]) == 51
    assert set(frame["subset"].astype(str)) == {"F1", "M1", "X1"}


def test_new_take_is_processed_alone(ws):
    add_external(ws, "again", 2)
    status = a2f(ws, "status", "shard", *SETS, check=True).stdout
    stale = [line.split(":")[0] for line in status.splitlines() if ": " in line and "(maybe)" not in line]
    assert sorted(stale) == ["align@X1/again", "features@X1/again", "import@X1/again"]


def test_window_is_the_takes_own_frames_centred(ws):
    takes = load_takes(ws / "shards", ["F1"])
    data = FrameWindows(takes, only_valid=False)
    t0, t1 = takes[0], takes[1]
    w, target, _ = data[40]
    assert torch.equal(w, torch.from_numpy(t0.features[8:72]))
    assert torch.allclose(target, torch.from_numpy(t0.targets[40] / 100))
    last = len(t0.valid) - 1
    w_end, _, _ = data[last]
    assert torch.equal(w_end[32:], torch.from_numpy(np.repeat(t0.features[-1:], 32, axis=0)))  # padded, not the next take
    first_of_next, _, _ = data[len(t0.valid)]
    assert torch.equal(first_of_next[:32], torch.from_numpy(np.repeat(t1.features[:1], 32, axis=0)))


def test_batched_fetch_equals_item_fetch(ws):
    data = FrameWindows(load_takes(ws / "shards", ["M1"]))
    idx = [3, 99, 7, 250]
    xb, yb, mb = data.__getitems__(idx)
    for j, i in enumerate(idx):
        x, y, m = data[i]
        assert torch.equal(xb[j], x) and torch.equal(yb[j], y) and torch.equal(mb[j], m)
    loader = DataLoader(data, batch_size=50, shuffle=True, collate_fn=collate_batch)
    assert sum(len(b[0]) for b in loader) == len(data)


def test_contiguous_runs_with_worker_processes(ws):
    runs = ContiguousRuns(load_takes(ws / "shards", ["F1"]), run_length=16)
    loader = DataLoader(runs, batch_size=4, num_workers=2)
    batches = list(loader)
    assert sum(b[0].shape[0] for b in batches) == len(runs.runs())
    x, y, m, v = batches[0]
    assert x.shape[1:] == (16, 64, 39) and y.shape[1:] == (16, 51)
    assert torch.equal(x[0, 1, :-1], x[0, 0, 1:])  # adjacent frames: windows shifted by one


def test_rejected_export_creates_no_take(ws, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("timestamp,frame,tracking,JawOpen\n0.0,0,1,10\n0.0,1,1,11\n")
    wav = ws / "raw" / "X1" / "ext" / "audio.wav"
    proc = a2f(ws, "add-take", "--solver", str(bad), "--audio", str(wav), "--subset", "M2", "--take", "bad")
    assert proc.returncode == 2 and "line 3, column timestamp: duplicate time" in proc.stderr
    assert not (ws / "raw" / "M2").exists() or not list((ws / "raw" / "M2").iterdir())
    escape = a2f(ws, "add-take", "--solver", str(bad), "--audio", str(wav), "--subset", "../x")
    assert escape.returncode == 2 and "no path separators" in escape.stderr


def test_adding_a_take_writes_one_shard_file_and_the_manifest(tmp_path):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    add_external(ws, "a", 1)
    add_external(ws, "b", 2)
    a2f(ws, "run", "shard", check=True, timeout=300)
    before = json.loads((ws / "shards" / MANIFEST).read_text())["files"]
    inodes = {rel: (ws / "shards" / rel).stat().st_ino for rel in before}
    add_external(ws, "c", 3)
    a2f(ws, "run", "shard", check=True, timeout=300)
    after = json.loads((ws / "shards" / MANIFEST).read_text())["files"]
    new = sorted(set(after) - set(before))
    assert len(new) == 1 and new[0].endswith("/take=c.parquet")
    for rel, info in before.items():  # the old takes' files: the same bytes, not rewritten (the same inode)
        assert after[rel] == info and (ws / "shards" / rel).stat().st_ino == inodes[rel]
    feature = ws / "features" / "X1" / "c" / "frames.parquet"
    assert (ws / "shards" / new[0]).stat().st_ino == feature.stat().st_ino  # linked from its features file
    assert len(pd.read_parquet(ws / "shards")) == sum(v["rows"] for v in after.values())


def test_shards_carry_the_lpc_of_the_aligned_audio_unless_features_lpc_is_off(ws):
    from dataset.audio import read_mono
    from dataset.features.mfcc import FeatureParams
    from dataset.features.lpc import lpc_frames
    from dataset.features.stage import take_features

    take = load_takes(ws / "shards", ["F1"])[0]
    audio, _ = read_mono(ws / "aligned" / take.take / "audio.wav")
    assert take.lpc.shape == (len(take.valid), 128) and np.array_equal(take.lpc, lpc_frames(audio, len(take.valid)))
    table, _ = take_features(ws / "aligned" / take.take, take.take, FeatureParams(lpc=False))
    assert "lpc" not in table.column_names and table.num_rows == len(take.valid)
