"""`a2f takes` and `a2f show` on a real small workspace: one row per take, each stage's state, from the records."""

from __future__ import annotations

import json
import shutil

from tests.conftest import a2f
from tests.daily import LOST, SHIFTED, copy

COLUMNS = {"take", "subset", "actor", "rig", "split", "duration_s", "frames", "dropped", "masked_pct", "offset_ms",
           "offset_z", "drift_ppm", "qa", "import", "align", "features"}


def _rows(ws, *args):
    return {r["take"]: r for r in json.loads(a2f(ws, "takes", "--format", "json", *args, check=True).stdout)}


def test_one_row_per_take_with_its_measures_and_states(daily):
    rows = _rows(daily)
    takes = sorted(f"{p.parent.name}/{p.name}" for p in (daily / "raw").glob("*/*") if (p / "session.json").is_file())
    assert sorted(rows) == takes and COLUMNS <= set(rows[takes[0]])
    good = rows["M1/sim-000"]
    assert good["actor"] == "M" and good["rig"] == "faceshift51" and good["split"] in ("train", "validation", "test")
    assert 40 < good["duration_s"] < 50 and good["frames"] > 1200 and good["offset_z"] > 4 and good["drift_ppm"] is not None
    states = {(t, s): r[s] for t, r in rows.items() for s in ("import", "align", "features")}
    assert all(v == "done" for v in states.values()), {k: v for k, v in states.items() if v != "done"}
    assert rows[SHIFTED]["drift_ppm"] is None and rows[LOST]["masked_pct"] > 35
    assert set(_rows(daily, "--subset", "M1")) == {t for t in takes if t.startswith("M1/")}


def test_states_say_stale_why_failed_with_the_error_and_not_run(daily, tmp_path):
    ws = copy(daily, tmp_path / "ws")
    broken = ws / "raw" / "M1" / "broken"
    shutil.copytree(ws / "raw" / "M1" / "sim-000", broken)
    session = json.loads((broken / "session.json").read_text())
    (broken / "session.json").write_text(json.dumps({**session, "take_id": "broken"}))
    (broken / "solver.csv").write_text("timestamp,frame,JawOpen\n0.0,0,abc\n")
    proc = a2f(ws, "run", "align", "-k")
    assert proc.returncode == 1
    text = (ws / "params.yaml").read_text()
    (ws / "params.yaml").write_text(text.replace("max_gap_frames: 3", "max_gap_frames: 4"))
    report = ws / "aligned" / "F1" / "sim-002" / "align_report.json"
    report.write_text(report.read_text() + " ")  # edited by hand after its run
    rows = _rows(ws)
    assert rows["F1/sim-002"]["align"] == "stale: param align changed; out aligned/F1/sim-002/ modified"
    assert rows["M1/broken"]["import"].startswith("failed: ") and "solver.csv" in rows["M1/broken"]["import"]
    assert rows["M1/broken"]["align"] == rows["M1/broken"]["features"] == "not run"
    assert rows["F1/sim-001"]["import"] == "done"
    assert rows["F1/sim-001"]["align"] == "stale: param align changed"
    table = a2f(ws, "takes", check=True).stdout
    assert "failed: " in table and "stale: param align changed" in table


def test_show_gives_every_record_of_a_take_with_workspace_paths(daily):
    doc = json.loads(a2f(daily, "show", "F1/sim-001", "--format", "json", check=True).stdout)
    assert doc["session"]["file"] == "raw/F1/sim-001/session.json" and doc["session"]["take_id"] == "sim-001"
    assert doc["import"]["rows_out"] > 0 and doc["align"]["frames"] > 0 and doc["qa"]["passed"]
    assert doc["shard"]["file"].startswith("shards/subset=F1/split=") and doc["shard"]["rows"] == doc["align"]["frames"]
    assert str(daily) not in json.dumps(doc)  # paths relative to the workspace
    if doc["shard"]["split"] == "train":
        assert {"model": "models/F/mean_pose", "as": "trained on"} in doc["models"]
    held = json.loads(a2f(daily, "show", LOST, "--format", "json", check=True).stdout)
    assert held["shard"]["held_back"] and held["models"] == [] and not held["qa"]["passed"]
    proc = a2f(daily, "show", "F1/nope")
    assert proc.returncode == 2 and "F1/nope: no such take" in proc.stderr

