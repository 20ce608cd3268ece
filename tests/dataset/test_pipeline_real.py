"""The real Live Link Face capture through import, align, features and shard (skips without ../shared)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from tests.conftest import a2f


def test_real_livelink_capture_goes_through_every_stage(tmp_path, shared):
    root = tmp_path / "ws"
    a2f(tmp_path, "init", str(root), check=True)
    ll = shared / "data" / "livelink-neurosync"
    a2f(root, "add-take", "--solver", str(ll / "testset.csv"), "--audio", str(ll / "audio.wav"), "--subset", "M2",
        "--take", "neurosync", check=True)
    a2f(root, "run", "shard", "--set", "capture.takes=[]", check=True, timeout=600)
    report = json.loads((root / "aligned" / "M2" / "neurosync" / "align_report.json").read_text())
    assert report["frames"] == pytest.approx(20.3 * 30, abs=3)  # 60 FPS resampled to 30
    assert report["clock_source"] == "session.json"
    rows = pd.read_parquet(root / "shards", filters=[("take", "==", "M2/neurosync")])
    assert len(rows) == report["frames"] and rows["valid"].all()
