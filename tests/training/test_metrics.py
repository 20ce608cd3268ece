"""`a2f metrics show|diff` on the real rmse.json shape: run folders and git revisions, old/new/delta per model and set."""

from __future__ import annotations

import json
import subprocess

from tests.conftest import a2f


def _report(hmm_f1: float, hmm_std_ratio: float = 0.4127) -> dict:
    """rmse.json as `evaluate` writes it (the parts metrics reads, with the rest of its shape)."""
    return {"units": "0-1",
            "motion_summary": {"hmm": {"F1": {"r": 0.61, "std_ratio": hmm_std_ratio, "p99_ratio": None, "channels": 12}},
                               "bilstm_attn_32": {"FG": {"r": 0.72, "std_ratio": 0.8, "p99_ratio": 0.9, "channels": 40}}},
            "models": {"bilstm_attn_32": {"F1": 0.0402, "M1": 0.0484, "mean": 0.0443},
                       "hmm": {"F1": hmm_f1, "M1": 0.0512, "mean": round((hmm_f1 + 0.0512) / 2, 5)}},
            "real": {"bilstm_attn_32": {"FG": 0.0232, "mean": 0.0232}},
            "table1": {"bilstm_attn_32": {"F1": 0.0402}, "lstm": {"F1": 0.0402, "model": "lstm_32"}},
            "per_channel": {}, "note": "..."}


def _workspace(root, report):
    (root / "reports").mkdir(parents=True)
    (root / "reports" / "rmse.json").write_text(json.dumps(report))
    return root


def test_diff_between_two_run_folders(tmp_path):
    old = _workspace(tmp_path / "yesterday", _report(0.0513))
    new = _workspace(tmp_path / "today", _report(0.0500))
    proc = a2f(new, "metrics", "diff", str(old))
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("simulated  hmm") and " F1 " in x)
    assert line.split()[-3:] == ["0.0513", "0.0500", "-0.0013"]
    rows = json.loads(a2f(new, "metrics", "diff", str(old), "--format", "json", "--changed").stdout)
    assert {(r["model"], r["set"]) for r in rows} == {("hmm", "F1"), ("hmm", "mean")}
    shown = a2f(new, "metrics", "show", "--format", "md").stdout
    assert "| real | bilstm_attn_32 | FG | 0.0232 |" in shown


def test_diff_shows_a_changed_std_ratio_beside_rmse(tmp_path):
    old = _workspace(tmp_path / "yesterday", _report(0.0513, hmm_std_ratio=0.4127))
    new = _workspace(tmp_path / "today", _report(0.0513, hmm_std_ratio=0.5502))
    rows = json.loads(a2f(new, "metrics", "diff", str(old), "--format", "json", "--changed").stdout)
    assert rows == [{"table": "motion", "model": "hmm", "set": "F1 std_ratio", "old": 0.4127, "new": 0.5502, "delta": 0.1375}]
    shown = a2f(new, "metrics", "show").stdout.splitlines()
    motion = [x.split() for x in shown if x.startswith("motion")]
    assert motion == [["motion", "bilstm_attn_32", "FG", "p99_ratio", "0.9000"], ["motion", "bilstm_attn_32", "FG", "r", "0.7200"],
                      ["motion", "bilstm_attn_32", "FG", "std_ratio", "0.8000"], ["motion", "hmm", "F1", "r", "0.6100"],
                      ["motion", "hmm", "F1", "std_ratio", "0.5502"]]  # a null median is left out
    assert ["simulated", "hmm", "F1", "0.0513"] in [x.split() for x in shown]  # the RMSE keys as they were


def test_diff_against_a_git_revision(tmp_path):
    ws = _workspace(tmp_path / "ws", _report(0.0513))
    for cmd in (["init", "-q"], ["add", "reports/rmse.json"],
                ["-c", "user.email=a@b", "-c", "user.name=a", "commit", "-qm", "run 1"]):
        subprocess.run(["git", "-C", str(ws), *cmd], check=True)
    (ws / "reports" / "rmse.json").write_text(json.dumps(_report(0.0490)))
    proc = a2f(ws, "metrics", "diff", "HEAD", "--changed")
    assert proc.returncode == 0, proc.stderr
    assert "-0.0023" in proc.stdout


def test_unknown_source_is_one_line(tmp_path):
    ws = _workspace(tmp_path / "ws", _report(0.05))
    proc = a2f(ws, "metrics", "diff", "no-such-run")
    assert proc.returncode == 2 and "neither a run folder" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_version(tmp_path):
    proc = a2f(tmp_path, "--version")
    assert proc.returncode == 0 and proc.stdout.startswith("a2f ")


def test_diff_across_two_runs_with_a_changed_param(daily, tmp_path):
    from tests.daily import LOST, copy

    ws = copy(daily, tmp_path / "ws")
    text = (ws / "params.yaml").read_text()
    (ws / "params.yaml").write_text(text.replace("max_masked_fraction: 0.2", "max_masked_fraction: 0.5"))
    a2f(ws, "run", "-j", "2", check=True, timeout=900)  # the take with 40 % tracker loss now trains
    assert LOST in a2f(ws, "show", LOST, check=True).stdout
    rows = json.loads(a2f(ws, "metrics", "diff", str(daily), "--format", "json", check=True).stdout)
    qa = {(r["model"], r["set"]): (r["old"], r["new"], r["delta"]) for r in rows if r["table"] == "qa"}
    assert qa[("-", "passed")] == (6, 7, 1) and qa[("-", "held back")] == (2, 1, -1)
    assert qa[("max_masked_fraction", "held back")] == (1, None, None)
    rmse = [r for r in rows if r["table"] == "simulated"]
    assert rmse and all(r["old"] is not None and r["new"] is not None for r in rmse)
    assert any(r["delta"] != 0 for r in rmse if r["model"] != "mean_pose" or r["set"] == "F1")  # F1 trained on more
    table = a2f(ws, "metrics", "diff", str(daily), "--changed", check=True).stdout
    assert ["qa", "-", "passed", "6", "7", "+1"] in [line.split() for line in table.splitlines()]
