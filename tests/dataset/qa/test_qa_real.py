"""The default QA gates on the real captures in ../shared: the Live Link take and every FACEGOOD take pass."""

from __future__ import annotations

import json

from tests.conftest import a2f

FG = "data/facegood-1114"
FG_MOUTH = "mouth_suck_dl,mouth_lowerLipDepress_l,mouth_lowerLipDepress_r"


def test_real_captures_pass_the_default_gates(tmp_path, shared):
    root = tmp_path / "ws"
    a2f(tmp_path, "init", str(root), "--no-simulator", check=True)
    ll = shared / "data" / "livelink-neurosync"
    a2f(root, "add-take", "--solver", str(ll / "testset.csv"), "--audio", str(ll / "audio.wav"), "--subset", "LL",
        "--actor", "LL", "--rig", "arkit52", "--take", "neurosync", check=True)
    for n in range(1, 6):
        a2f(root, "add-take", "--solver", str(shared / FG / "bs_value" / f"bs_value_1114_2_0{n}.npy"),
            "--channel-names", str(shared / FG / "bs_name.npy"), "--rig", "facegood116", "--mouth", FG_MOUTH, "--fps", "30",
            "--audio", str(shared / FG / "wav" / f"1114_2_0{n}.wav"), "--subset", "FG", "--take", f"1114_2_0{n}", check=True)
    a2f(root, "run", "qa", "-j", "2", check=True, timeout=600)
    verdicts = json.loads((root / "qa" / "verdicts.json").read_text())["takes"]
    assert sorted(verdicts) == ["FG/1114_2_01", "FG/1114_2_02", "FG/1114_2_03", "FG/1114_2_04", "FG/1114_2_05", "LL/neurosync"]
    failed = {t: [f["reason"] for f in v["failed"]] for t, v in verdicts.items() if v["failed"]}
    assert failed == {}
    assert all(v["measures"]["offset_checked"] and v["measures"]["offset_z"] > 5 for v in verdicts.values())
    rows = {r["take"]: r for r in json.loads(a2f(root, "takes", "--format", "json", check=True).stdout)}
    assert sorted(rows) == sorted(verdicts) and all(r["qa"] == "pass" for r in rows.values())
    assert rows["LL/neurosync"]["rig"] == "arkit52" and rows["FG/1114_2_01"]["rig"] == "facegood116"
    assert all(r["import"] == r["align"] == "done" and r["features"] == "not run" for r in rows.values()), rows
    shown = json.loads(a2f(root, "show", "LL/neurosync", "--format", "json", check=True).stdout)
    assert shown["import"]["format"] == "livelink" and shown["qa"]["passed"] and shown["shard"] is None
