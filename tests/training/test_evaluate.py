"""The Table 1 report: shape of rmse.json, sets without test takes left out, best per column marked."""

from __future__ import annotations

import json

from tests.training.conftest import write_tiny_shards
from training.evaluate import evaluate
from training.report import markdown, plots
from training.stage import fit_item

DEMO = {"epochs": 1, "lr": 0.003, "batch_runs": 2, "run_length": 10, "threads": 1, "max_runs_per_epoch": 4,
        "hmm": {"states": 3, "components": 3}}


def test_report_has_table1_shape(tmp_path):
    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1", "F2", "M1"))
    (tmp_path / "shards" / "subset=M1" / "split=test" / "part-00000.parquet").unlink()  # M1: no test takes
    manifest = json.loads((shards / "_manifest.json").read_text())
    del manifest["files"]["subset=M1/split=test/part-00000.parquet"]
    (shards / "_manifest.json").write_text(json.dumps(manifest))
    models = tmp_path / "models"
    for item in ("F/mean_pose", "F/hmm", "F/bilstm_attn_8", "F/lstm_8", "F/lstm_16", "M/mean_pose"):
        out = models / item
        out.mkdir(parents=True)
        fit_item(item, shards, out, DEMO, log=lambda s: None)
    report, kept = evaluate(shards, models)
    assert report["units"] == "0-1"
    assert set(report["models"]) == {"mean_pose", "hmm", "bilstm_attn_8", "lstm_8", "lstm_16"}  # sizes kept apart
    assert report["models"]["lstm_8"] != report["models"]["lstm_16"]
    best = min(("lstm_8", "lstm_16"), key=lambda k: report["models"][k]["mean"])
    assert report["table1"]["lstm"] == {**report["models"][best], "model": best} and "lstm_8" not in report["table1"]
    for row in report["models"].values():
        assert "M1" not in row and "M2" not in row  # no test takes: left out, not zero
        assert abs(row["mean"] - (row["F1"] + row["F2"]) / 2) < 1e-4
    md = markdown(report)
    assert "| LSTM (8) |" in md and "| LSTM (16) |" in md
    assert "| Algorithm | Mean | F1 | F2 |" in md and "**" in md and "paper's Table 1" in md
    written = plots(report, kept, models, tmp_path)
    assert (tmp_path / "rmse.png").stat().st_size > 1000 and (tmp_path / "curves_F1.png").exists()
    assert any(p.parent.name == "curves" for p in written)
    json.dumps(report)
