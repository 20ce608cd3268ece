"""QA gates on a real small workspace: the defaults pass every good take and hold back the broken ones."""

from __future__ import annotations

import csv
import io
import json

import pytest

from dataset.shards.stage import MANIFEST
from tests.conftest import a2f
from tests.daily import LOST, SHIFTED, copy


def _verdicts(ws):
    return json.loads((ws / "qa" / "verdicts.json").read_text())["takes"]


def _sharded(ws):
    return {f["take"] for f in json.loads((ws / "shards" / MANIFEST).read_text())["files"].values()}


def test_default_gates_pass_every_good_simulated_take(daily):
    good = {t: v for t, v in _verdicts(daily).items() if "/sim-" in t}
    assert len(good) >= 6 and all(v["passed"] and not v["failed"] for v in good.values()), good
    assert set(good) <= _sharded(daily)


def test_a_300ms_shift_without_clock_data_is_held_back(daily):
    v = _verdicts(daily)[SHIFTED]
    assert not v["passed"] and {f["gate"] for f in v["failed"]} == {"max_offset_s", "max_drift_ppm"}
    assert 200 < 1000 * v["measures"]["offset_s"] < 320  # the check finds the shift; the gate refuses to trust it
    assert SHIFTED not in _sharded(daily)
    assert SHIFTED not in (daily / "shards" / MANIFEST).read_text()  # training reads nothing of a held-back take
    log = (daily / "logs" / "qa.log").read_text()
    assert f"qa {SHIFTED}: held back: audio +" in log and "audio_clock.csv) is missing" in log


def test_40_percent_tracker_loss_is_held_back(daily):
    v = _verdicts(daily)[LOST]
    assert not v["passed"] and [f["gate"] for f in v["failed"]] == ["max_masked_fraction"]
    assert 0.35 < v["measures"]["masked_fraction"] < 0.5
    assert LOST not in _sharded(daily)


def test_takes_lists_held_back_takes_with_their_reasons(daily):
    proc = a2f(daily, "takes", check=True)
    assert f"{LOST}: held back: 4" in proc.stdout and "tracker lost" in proc.stdout
    rows = list(csv.DictReader(io.StringIO(a2f(daily, "takes", "--format", "csv", check=True).stdout)))
    qa = {r["take"]: r["qa"] for r in rows}
    assert qa[SHIFTED] == "held back: max_offset_s, max_drift_ppm" and qa["F1/sim-000"] == "pass"
    held = json.loads(a2f(daily, "takes", "--held-back", "--format", "json", check=True).stdout)
    assert sorted(r["take"] for r in held) == sorted([SHIFTED, LOST])


def test_accept_lets_one_take_through_and_reruns_only_qa_and_shard(daily, tmp_path):
    ws = copy(daily, tmp_path / "ws")
    before = {p.relative_to(ws): p.read_bytes() for p in (ws / "shards").rglob("*.parquet")}
    proc = a2f(ws, "qa", "accept", SHIFTED, "--reason", "offset checked by ear", check=True)
    assert "max_drift_ppm, max_offset_s" in proc.stdout
    assert "# TAKE: {gates:" in (ws / "params.yaml").read_text()  # the params file keeps its comments
    status = a2f(ws, "status", check=True).stdout.splitlines()
    sure = [line.split(":")[0] for line in status if ": " in line and "(maybe)" not in line]
    assert sure == ["qa"] and "param qa changed (accept.F1/shift300 added)" in status[0]
    run = a2f(ws, "run", check=True, timeout=600).stderr
    ran = {line.split()[0]: int(line.split()[2]) for line in run.splitlines() if line[:1].isalpha() and len(line.split()) > 5
           and line.split()[1].isdigit()}
    assert ran["qa"] == ran["shard"] == 1 and ran["import"] == ran["align"] == ran["features"] == 0
    assert SHIFTED in _sharded(ws)
    after = {p.relative_to(ws): p.read_bytes() for p in (ws / "shards").rglob("*.parquet")}
    assert set(after) - set(before) == {next(p for p in after if "shift300" in str(p))}
    assert all(after[p] == data for p, data in before.items())  # the other takes' files and splits are as they were
    qa = {r["take"]: r["qa"] for r in json.loads(a2f(ws, "takes", "--format", "json", check=True).stdout)}
    assert qa[SHIFTED] == "pass (accepted: max_offset_s, max_drift_ppm)"
    a2f(ws, "qa", "revoke", SHIFTED, check=True)
    assert "F1/shift300" not in (ws / "params.yaml").read_text()


def test_changing_a_gate_that_moves_no_take_retrains_nothing(daily, tmp_path):
    ws = copy(daily, tmp_path / "ws")
    text = (ws / "params.yaml").read_text()
    (ws / "params.yaml").write_text(text.replace("max_drift_ppm: 250", "max_drift_ppm: 300"))
    run = a2f(ws, "run", check=True, timeout=600).stderr
    table = {line.split()[0]: line.split() for line in run.splitlines() if len(line.split()) > 5 and line.split()[1].isdigit()}
    assert table["qa"][2] == table["shard"][2] == "1"
    assert table["train"][2] == "0"  # shards identical: no model retrains
    assert table["evaluate"][2] == "1"  # the report shows the gates


def test_a_new_take_that_is_held_back_retrains_nothing(daily, tmp_path):
    from tests.daily import tracker_loss

    ws = copy(daily, tmp_path / "ws")
    tracker_loss(ws / "raw", "M1/sim-001", "loss50", fraction=0.5, seed=1)
    run = a2f(ws, "run", check=True, timeout=600).stderr
    table = {line.split()[0]: line.split() for line in run.splitlines() if len(line.split()) > 5 and line.split()[1].isdigit()}
    assert table["import"][2] == table["align"][2] == table["features"][2] == "1"  # only the new take is ingested
    assert table["shard"][2] == "1" and table["train"][2] == "0"  # its shards are byte-identical: no model retrains
    assert "  qa: warning: qa M1/loss50: held back: " in run  # said in the run's output


def test_qa_commands_refuse_bad_input_in_one_line(daily, tmp_path):
    ws = copy(daily, tmp_path / "ws")
    for args, expect in ((("accept", "F1/nope", "--reason", "x"), "F1/nope: no such take"),
                         (("accept", SHIFTED), "--reason is required"),
                         (("accept", SHIFTED, "--gate", "max_offset", "--reason", "x"), "--gate max_offset: unknown gate"),
                         (("revoke", LOST), f"{LOST}: not accepted")):
        proc = a2f(ws, "qa", *args)
        assert proc.returncode != 0 and expect in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    text = (ws / "params.yaml").read_text()
    (ws / "params.yaml").write_text(text.replace("max_masked_fraction: 0.2", "max_masked_fraction: lots"))
    proc = a2f(ws, "run", "qa")
    assert proc.returncode != 0 and "qa.max_masked_fraction: expected a number or null" in proc.stderr


def _small(tmp_path):
    """A workspace without a simulator holding one small take, T1/a."""
    from tests.rig_takes import write_take

    ws = tmp_path / "small"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    values, names, audio = write_take(tmp_path / "src", 0, seconds=2)
    a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio), "--subset", "T1",
        "--take", "a", "--fps", "30", "--rig", "toy6", check=True)
    return ws


@pytest.mark.parametrize("reason", ["seen\u2028by ear", "seen\x7f", "seen \u202eraeb", "seen \udcff"])
def test_reason_that_is_not_one_printable_line_is_refused(tmp_path, reason):
    ws = _small(tmp_path)
    before = (ws / "params.yaml").read_bytes()
    proc = a2f(ws, "qa", "accept", "T1/a", "--gate", "max_offset_s", "--reason", reason)
    assert proc.returncode == 2 and "--reason: character U+" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert (ws / "params.yaml").read_bytes() == before
    a2f(ws, "qa", "accept", "T1/a", "--gate", "max_offset_s", "--reason", "checked", check=True)  # later accepts work
    a2f(ws, "qa", "revoke", "T1/a", check=True)


def test_take_id_must_name_a_take_folder(tmp_path):
    ws = _small(tmp_path)
    for take in ("../..", "T1/..", "./T1"):
        proc = a2f(ws, "qa", "accept", take, "--gate", "max_offset_s", "--reason", "x")
        assert proc.returncode == 2 and "no such take" in proc.stderr, (take, proc.stderr)
    assert "accept: {}" in (ws / "params.yaml").read_text()


def test_accept_record_round_trips_any_text():
    from dag import yamlio
    from dataset.qa.accept import with_accept

    hostile = "a\u2028b\u2029c\x85d\x7fe\x00f\ufeffg\U000e0001h \"q\" \\ #x: {y}"
    accept = {f"T1/{hostile}": {"gates": ["all"], "reason": hostile, "by": hostile, "on": "2026-01-01"}}
    text = with_accept("qa:\n  accept: {}\n", accept)
    assert yamlio.load(text, "params.yaml")["qa"]["accept"] == accept


def test_a_silent_take_is_held_back_with_the_microphone_named_first(tmp_path):
    import numpy as np
    import soundfile as sf

    from tests.rig_takes import write_take

    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    for take, seed in (("spoken", 0), ("muted", 1), ("dead", 2)):
        values, names, audio = write_take(tmp_path / take, seed, seconds=8)
        hiss = np.random.default_rng(seed).normal(0, 12 / 32768, 8 * 16000)  # the simulator's room tone: -68.5 dBFS
        if take != "spoken":
            sf.write(audio, (hiss if take == "muted" else 0 * hiss).astype(np.float32), 16000, subtype="PCM_16")
        a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio), "--subset",
            "T1", "--take", take, "--fps", "30", "--rig", "toy6", "--mouth", "jaw_drop", check=True)
    others = [f"qa.{g}=null" for g in ("min_offset_z", "max_offset_s", "max_masked_fraction", "max_dropped_fraction",
                                        "max_drift_ppm")]
    a2f(ws, "run", "shard", *(a for s in others for a in ("--set", s)), check=True)  # only the silence gate on
    v = _verdicts(ws)
    assert v["T1/spoken"]["passed"] and -30 < v["T1/spoken"]["measures"]["audio_dbfs"] < -10
    assert [f["reason"] for f in v["T1/dead"]["failed"]] == [
        "audio silent (level -120.0 dBFS, peak -120.0 dBFS; limit -50 dBFS): check the microphone (dead or muted?)"]
    assert [f["gate"] for f in v["T1/muted"]["failed"]] == ["min_audio_dbfs"]
    assert -72 < v["T1/muted"]["measures"]["audio_dbfs"] < -65 and v["T1/muted"]["measures"]["audio_active_fraction"] == 0
    assert _sharded(ws) == {"T1/spoken"}
    a2f(ws, "run", "qa", check=True)  # the default gates: the silent takes fail the offset check too, after the silence
    v = _verdicts(ws)
    assert [f["gate"] for f in v["T1/dead"]["failed"]] == ["min_audio_dbfs", "min_offset_z"]  # z 0: no energy to match
    out = a2f(ws, "takes", check=True).stdout
    assert "T1/muted: held back: audio silent (level -6" in out and "T1/spoken: held back: audio" not in out
