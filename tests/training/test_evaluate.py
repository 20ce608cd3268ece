"""The Table 1 report: shape of rmse.json, sets without test takes left out, best per column marked; beside RMSE,
whether the face moves (Pearson r, std and p99 ratios of prediction over truth)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dataset.shards.loader import TakeArrays
from tests.training.conftest import write_tiny_shards
from training import motion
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


# ---- does the face move? motion statistics beside RMSE ----------------------------------------------------------


def _takes(n: int = 300, width: int = 3) -> list[TakeArrays]:
    """Two takes of moving truth (0-100), channel 2 unrecorded in the second take's last frames, some frames invalid."""
    rng = np.random.default_rng(1)
    out = []
    for i in range(2):
        targets = (50 + 30 * np.sin(np.arange(n)[:, None] / (5 + i) + np.arange(width)) + rng.normal(0, 3, (n, width)))
        mask, valid = np.ones((n, width), bool), np.ones(n, bool)
        valid[:10] = False
        if i:
            mask[-50:, 2] = False
        out.append(TakeArrays(f"S/t{i}", "S", np.zeros((n, 39), np.float32), targets.astype(np.float32), mask, valid))
    return out


def _truth(takes: list[TakeArrays]) -> list[np.ndarray]:
    return [t.targets / 100.0 for t in takes]


def test_a_prediction_equal_to_the_truth_scores_one_everywhere():
    takes = _takes()
    preds = _truth(takes)
    for p, t in zip(preds, takes):  # what is not scored (invalid frames, unrecorded values) does not count
        p[~t.valid] = 0.9
        p[~t.mask] = 0.0
    for j in range(3):
        s = motion.channel_stats(preds, takes, j)
        assert s["r"] == pytest.approx(1.0, abs=1e-9) and s["std_ratio"] == pytest.approx(1.0, abs=1e-9)
        assert s["p99_ratio"] == pytest.approx(1.0, abs=1e-9)


def test_half_amplitude_around_the_mean_halves_the_std_ratio_and_keeps_r():
    takes = _takes()
    y, _ = motion.frames(_truth(takes), takes, 1)
    preds = [y.mean() + 0.5 * (p - y.mean()) for p in _truth(takes)]
    s = motion.channel_stats(preds, takes, 1)
    assert s["r"] == pytest.approx(1.0, abs=1e-9) and s["std_ratio"] == pytest.approx(0.5, abs=1e-9)
    assert 0.5 < s["p99_ratio"] < 1.0  # the peaks fall short of the truth's


def test_the_mean_pose_has_r_zero_and_std_ratio_zero():
    takes = _takes()
    mean = np.concatenate([t.targets[t.valid] for t in takes]).mean(axis=0) / 100.0
    s = motion.channel_stats([np.tile(mean, (len(t.valid), 1)) for t in takes], takes, 0)
    assert s["r"] == 0.0 and s["std_ratio"] == 0.0
    assert s["p99_ratio"] == pytest.approx(mean[0] / np.percentile(motion.frames(_truth(takes), takes, 0)[1], 99))


def test_degenerate_truth_gives_null_ratios_never_nan():
    assert motion.stats(np.array([0.1, 0.3, 0.2]), np.zeros(3)) == {"r": 0.0, "std_ratio": None, "p99_ratio": None}
    assert motion.stats(np.full(3, 0.2), np.array([0.5, 0.1, 0.5])) == {"r": 0.0, "std_ratio": 0.0, "p99_ratio": 0.4}
    assert motion.stats(np.empty(0), np.empty(0)) == {"r": None, "std_ratio": None, "p99_ratio": None}
    assert motion.stats(np.array([0.5, 0.1]), np.array([0.1, 0.5]))["r"] == pytest.approx(-1.0)


def test_summary_takes_medians_over_channels_that_move_enough_else_all():
    per = {"a": {"r": 0.2, "std_ratio": 0.1, "p99_ratio": None}, "b": {"r": 0.6, "std_ratio": 0.3, "p99_ratio": 0.8},
           "c": {"r": 0.9, "std_ratio": 0.9, "p99_ratio": 0.9}, "d": {"r": 1.0, "std_ratio": 1.0, "p99_ratio": 1.0}}
    stds = {"a": 0.2, "b": 0.1, "c": 0.06, "d": 0.02}
    assert motion.rounded(motion.summary(per, stds, 0.05)) == {"r": 0.6, "std_ratio": 0.3, "p99_ratio": 0.85, "channels": 3}
    assert motion.rounded(motion.summary(per, {c: 0.02 for c in per}, 0.05)) == {"r": 0.75, "std_ratio": 0.6, "p99_ratio": 0.9,
                                                                    "channels": 4}


def test_summary_is_over_the_moving_mouth_channels_when_the_rig_says_which_they_are():
    per = {"jaw": {"r": 0.8, "std_ratio": 0.7, "p99_ratio": 0.7}, "lip": {"r": 0.6, "std_ratio": 0.5, "p99_ratio": 0.5},
           "brow": {"r": 0.0, "std_ratio": 0.2, "p99_ratio": 0.2}, "tongue": {"r": 0.1, "std_ratio": 0.1, "p99_ratio": 0.1}}
    stds = {"jaw": 0.2, "lip": 0.1, "brow": 0.1, "tongue": 0.01}
    assert motion.rounded(motion.summary(per, stds, 0.05, {"jaw", "lip", "tongue"})) == {
        "r": 0.7, "std_ratio": 0.6, "p99_ratio": 0.6, "channels": 2}  # the brow moves but is no mouth; the tongue is still
    assert motion.summary(per, stds, 0.05, {"tongue"})["channels"] == 3  # no mouth channel moves: every moving one


@pytest.fixture(scope="module")
def motion_report(tmp_path_factory):
    """An evaluation of mean pose and HMM on the tiny shards: F1 a real set, M1 a simulated one."""
    tmp = tmp_path_factory.mktemp("motion")
    shards = write_tiny_shards(tmp / "shards", subsets=("F1", "M1"))
    manifest = json.loads((shards / "_manifest.json").read_text())
    manifest["subsets"]["F1"]["simulated"] = False
    (shards / "_manifest.json").write_text(json.dumps(manifest))
    for item in ("F/mean_pose", "F/hmm", "M/mean_pose"):
        (tmp / "models" / item).mkdir(parents=True)
        fit_item(item, shards, tmp / "models" / item, DEMO, log=lambda s: None)
    report, _ = evaluate(shards, tmp / "models")
    return json.loads(json.dumps(report, allow_nan=False))  # as rmse.json holds it: no NaN


def test_rmse_json_has_motion_for_every_model_and_set(motion_report):
    rep = motion_report
    assert {(k, s) for k, row in rep["per_channel"].items() for s in row} == {
        ("mean_pose", "F1"), ("mean_pose", "M1"), ("hmm", "F1")}
    for k, row in rep["per_channel"].items():
        for s, chans in row.items():
            assert list(rep["motion"][k][s]) == list(chans)
            assert all(set(v) == {"r", "std_ratio", "p99_ratio"} for v in rep["motion"][k][s].values())
    assert rep["motion_summary"]["mean_pose"]["M1"]["r"] == 0.0 and rep["motion_summary"]["mean_pose"]["M1"]["std_ratio"] == 0.0
    assert rep["motion_summary"]["mean_pose"]["F1"]["channels"] == rep["motion_summary"]["hmm"]["F1"]["channels"] > 10
    hmm = rep["motion_summary"]["hmm"]["F1"]
    assert 0.1 < hmm["r"] < 1 and hmm["std_ratio"] > 0.2 and hmm["p99_ratio"] > 0.5
    assert hmm["r"] == round(hmm["r"], 4) and "truth std > 0.05" in rep["note"]


def test_rmse_md_says_whether_the_face_moves_after_each_table(motion_report):
    text = markdown(motion_report)
    title = "### Does the face move? (medians over the mouth channels, the rig's lower face, with truth std > 0.05)"
    assert text.count(title) == 2
    assert text.index("## Simulated") < text.index(title) < text.index("## Real speech") < text.rindex(title)
    r = motion_report["motion_summary"]["hmm"]["F1"]
    assert f"| HMM | F1 | {r['r']:.4f} | {r['std_ratio']:.4f} | {r['p99_ratio']:.4f} | {r['channels']} |" in text
    assert "| mean pose | M1 | 0.0000 | 0.0000 |" in text
    jaw = motion_report["motion"]["hmm"]["F1"]["JawOpen"]
    assert "| Channel | HMM | mean pose | r, HMM | std ratio, HMM |" in text
    assert next(x for x in text.splitlines() if x.startswith("| JawOpen |")).endswith(
        f"| {jaw['r']:.4f} | {jaw['std_ratio']:.4f} |")


def test_report_page_shows_the_motion_summary(motion_report):
    from training import site

    html = site.motion_table(motion_report, motion_report["real"])
    r = motion_report["motion_summary"]["hmm"]["F1"]
    assert "<th>median r</th><th>std ratio</th><th>p99 ratio</th>" in html
    assert f'<tr><td>HMM</td><td>F1</td><td data-v="{r["r"]}">{r["r"]:.4f}</td>' in html and "M1" not in html
    odd = {"real": {"a<b>": {"F1": 0.1, "mean": 0.1}}, "motion_summary": {"a<b>": {"F1": {"r": None, "channels": 0}}}}
    assert "<td>a&lt;b&gt;</td><td>F1</td><td data-v=\"\">-</td>" in site.motion_table(odd, odd["real"])


# ---- who wins: ours against the best baseline, per set ---------------------------------------------------------


def test_the_report_says_which_baseline_wins_and_by_how_much():
    from training.site import lead_table

    models = {"bilstm_attn_32": {"mean": 0.0318, "F1": 0.0250}, "bilstm_attn_64": {"mean": 0.0330, "F1": 0.0240},
              "lstm_32": {"mean": 0.0314, "F1": 0.0260}, "hmm": {"mean": 0.0505, "F1": 0.0480},
              "mean_pose": {"mean": 0.0200, "F1": 0.0100}}  # the mean pose is never the rival
    report = {"units": "0-1", "models": models}
    text = markdown(report)
    # Mean: the LSTM (0.0314) leads our best (ours-32, 0.0318) by 1 - 0.0314 / 0.0318 = 1.26 %
    assert "| Mean | ours-32 0.0318 | LSTM (32) 0.0314 | LSTM (32), by 1.3 % |" in text
    # F1: our best is ours-64 (0.0240), ahead of the LSTM's 0.0260 by 1 - 0.0240 / 0.0260 = 7.7 %
    assert "| F1 | ours-64 0.0240 | LSTM (32) 0.0260 | ours, by 7.7 % |" in text
    html = lead_table(models)
    assert html.count("<tr>") == 3 and "LSTM (32), by 1.3 %" in html and "ours, by 7.7 %" in html
