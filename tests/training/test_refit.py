"""Refit on train + validation takes and seed ensembles: one checkpoint, loaded and used like any other."""

from __future__ import annotations

import numpy as np
import torch

from training import checkpoint as ckpt
from training.infer import Animator
from training.stage import fit_item

SETTINGS = {"epochs": 3, "lr": 0.003, "batch_runs": 2, "run_length": 10, "threads": 1, "max_runs_per_epoch": 4,
            "patience": 3, "active_std": 0.005, "output_init": "mean", "window": 16, "attention_std": 1.0,
            "refit": True, "ensemble": 2}


def test_refit_ensemble_is_one_checkpoint_fitted_on_train_and_validation(tiny_shards, tmp_path):
    out = tmp_path / "m"
    out.mkdir()
    summary = fit_item("F/bilstm_attn_8", tiny_shards, out, SETTINGS, log=lambda s: None, workdir=tmp_path / "work")
    assert summary["refit"] and sorted(summary["fitted_on"]) == ["F1/train-0", "F1/train-1", "F1/validation-0",
                                                                 "F2/train-0", "F2/train-1", "F2/validation-0"]
    epochs = summary["selected_on_validation"]["best_epoch"]
    assert [m["epochs"] for m in summary["members"]] == [epochs, epochs]
    state = ckpt.load(out / "best.pt")
    assert state["members"] == 2 and state["features"]["window_frames"] == 16
    a = Animator.load(out / "best.pt")
    x = torch.randn(3, 16, 39)
    with torch.no_grad():
        both = a.net(x)
        one = torch.stack([m(x) for m in a.net.members]).mean(0)
    assert torch.allclose(both, one) and not torch.allclose(a.net.members[0](x), a.net.members[1](x))
    values = a.frames_from_features(np.random.default_rng(0).normal(size=(50, 39)).astype(np.float32))
    assert values.shape == (50, 51) and (values[:, :19] == values[0, :19]).all()  # F sets: upper face unrecorded, fixed


def test_baselines_refit_too(tiny_shards, tmp_path):
    out = tmp_path / "mp"
    out.mkdir()
    summary = fit_item("F/mean_pose", tiny_shards, out, {"refit": True}, log=lambda s: None)
    assert len(summary["fitted_on"]) == 6


def test_without_validation_takes_the_summary_says_what_chose_the_model(tmp_path):
    from tests.training.conftest import write_tiny_shards

    shards = write_tiny_shards(tmp_path / "s", takes_per_split=(("train", 2), ("test", 1)))
    out = tmp_path / "m"
    out.mkdir()
    logged = []
    settings = {k: v for k, v in SETTINGS.items() if k not in ("refit", "ensemble")}
    summary = fit_item("F/lstm_8", shards, out, settings, log=logged.append)
    assert summary["selected_by"] == "training loss (no validation takes)"
    assert any("no validation takes" in line for line in logged)


def test_killed_run_is_not_resumed_on_other_shards(tmp_path):
    from tests.training.conftest import write_tiny_shards

    old = write_tiny_shards(tmp_path / "old", seed=0)
    new = write_tiny_shards(tmp_path / "new", seed=1)  # takes arrived or changed since the kill
    work = tmp_path / "resume"
    settings = {"epochs": 2, "lr": 0.003, "batch_runs": 2, "run_length": 10, "threads": 1, "max_runs_per_epoch": 4}
    (tmp_path / "o1").mkdir()
    fit_item("F/lstm_8", old, tmp_path / "o1", settings, log=lambda s: None, workdir=work)  # left behind, as by a kill
    assert (work / "last.pt").is_file()
    logged = []
    (tmp_path / "o2").mkdir()
    fit_item("F/lstm_8", new, tmp_path / "o2", {**settings, "epochs": 3}, log=logged.append, workdir=work)
    assert not any("resumed from" in line for line in logged)
    assert any("other shards or settings: starting afresh" in line for line in logged)
    assert ckpt.load(tmp_path / "o2" / "last.pt")["epoch"] == 3
    logged.clear()
    (tmp_path / "o3").mkdir()
    fit_item("F/lstm_8", new, tmp_path / "o3", {**settings, "epochs": 3}, log=logged.append, workdir=work)
    assert any("resumed from" in line for line in logged)  # same shards and settings: the killed run goes on
    logged.clear()
    (tmp_path / "o4").mkdir()
    fit_item("F/lstm_8", new, tmp_path / "o4", {**settings, "epochs": 4}, log=logged.append, workdir=work)
    assert any("starting afresh" in line for line in logged)  # other settings: afresh, not an error
