"""The tune stage: folds by take that never hold a test take, a search on a tiny space, per-actor reruns."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from dataset.shards.stage import write_actor_views
from tests.conftest import a2f
from tests.rig_takes import write_take
from tests.training.conftest import write_tiny_shards
from training.folds import take_folds
from training.space import parse_space
from training.stage import settings_for
from training.tune import _actor_takes

TINY_TUNE = {"trials": 2, "folds": 2, "seed": 0, "model": "bilstm_attn_8", "pruner": {"startup_trials": 1, "warmup_epochs": 1},
             "space": {"lr": {"low": 0.001, "high": 0.01, "log": True}, "dropout": {"choices": [0.0, 0.2]}}}
TINY = {"epochs": 1, "lr": 0.003, "batch_runs": 4, "run_length": 25, "w2": 0.0, "patience": 8, "seed": 0, "threads": 1,
        "window": 16, "hmm": {"states": 4, "components": 2, "audio_features": 13}, "models": ["bilstm_attn_8", "mean_pose"]}


def test_folds_hold_out_every_non_test_take_once_and_never_a_test_take(tmp_path):
    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1", "F2"), frames=60)
    manifest = json.loads((shards / "_manifest.json").read_text())
    write_actor_views(shards, manifest)
    takes, view = _actor_takes(shards / "_actors" / "F.json", "F")
    ids = [t.take for t in takes]
    tests = {t for s in ("F1", "F2") for t in manifest["splits"][s]["test"]}
    folds = take_folds(ids, 4)
    held = [t for f in folds for t in f]
    assert sorted(held) == sorted(ids) and len(held) == len(set(held)) == 6
    assert not tests & set(held) and len(folds) == 4 and view["subsets"] == ["F1", "F2"]
    assert take_folds(list(reversed(ids)), 4) == folds  # the listing order chooses nothing
    assert sorted(map(len, take_folds(ids[:3], 5))) == [1, 1, 1]  # few takes: leave one out


@pytest.mark.parametrize("raw, message", [
    ({"lr": {"low": "3e-4", "high": 0.01}}, "tune.space.lr.low: '3e-4' is not a number"),
    ({"hidden": {"choices": [8, 16]}}, "tune.space.hidden: not a searchable setting"),
    ({"lr": {"low": 0.0, "high": 0.01, "log": True}}, "tune.space.lr: low 0.0 and high 0.01 make no range on a log scale"),
    ({"output_init": {"choices": [1]}}, "tune.space.output_init.choices: 1 is not a str"),
])
def test_a_bad_search_space_is_one_line_naming_the_field(raw, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        parse_space(raw)


def test_the_actors_own_settings_win_over_the_search(tmp_path):
    (tmp_path / "A").mkdir()
    (tmp_path / "A" / "best.json").write_text(json.dumps({"actor": "A", "settings": {"lr": 0.002, "dropout": 0.1}}))
    params = {"train": {"profile": "p", "profiles": {"p": {"lr": 0.003, "epochs": 5}}, "actors": {"A": {"dropout": 0.4}}}}
    said = []
    settings = settings_for(params, "A", tmp_path, said.append)
    assert settings["lr"] == 0.002 and settings["dropout"] == 0.4 and settings["epochs"] == 5
    assert any("the actor's settings win over the search" in line and "dropout" in line for line in said)
    assert settings_for(params, "B", tmp_path, said.append)["lr"] == 0.003  # no search for B: the profile's


def _workspace(tmp_path, actors: dict[str, int]):
    root = tmp_path / "ws"
    tmp_path.mkdir(parents=True, exist_ok=True)
    a2f(tmp_path, "init", str(root), "--no-simulator", check=True)
    params = yaml.safe_load((root / "params.yaml").read_text())
    params["tune"] = TINY_TUNE
    params["train"]["profile"] = "tiny"
    params["train"]["profiles"]["tiny"] = TINY
    params["train"]["actors"] = {}
    params["qa"]["min_offset_z"] = None  # 8 s takes are too short for a confident sync check
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    seed = 0
    for actor, n in actors.items():
        for i in range(n):
            _add(tmp_path, root, actor, i, seed)
            seed += 1
    return root


def _add(tmp_path, root, actor: str, i: int, seed: int) -> None:
    values, names, audio = write_take(tmp_path / f"src-{actor}{i}", seed)
    a2f(root, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio), "--subset",
        f"{actor}1", "--actor", actor, "--rig", "toy6", "--fps", "30", "--mouth", "jaw_drop", "--take", f"t{i}", check=True)


def _ran(proc) -> dict[str, int]:
    for line in (proc.stdout + proc.stderr).splitlines():
        cells = line.split()
        if cells and cells[0] == "tune":
            return {"items": int(cells[1]), "ran": int(cells[2])}
    raise AssertionError(proc.stdout + proc.stderr)


def test_search_on_synthetic_takes_reruns_only_the_actor_with_a_new_take(tmp_path):
    root = _workspace(tmp_path, {"A": 4, "B": 4})
    first = a2f(root, "run", "tune", "-j", "2", check=True, timeout=600)
    assert _ran(first) == {"items": 2, "ran": 2}
    best = json.loads((root / "tuned" / "A" / "best.json").read_text())
    tests = set(json.loads((root / "shards" / "_manifest.json").read_text())["splits"]["A1"]["test"])
    assert best["trials"] == 2 and best["searched"] and set(best["settings"]) == {"lr", "dropout"}
    assert best["takes"] == 3 and not tests & {t for f in best["folds"] for t in f}
    motion = best["cv"]["motion"]  # the out-of-fold predictions' motion, beside their RMSE
    assert set(motion) == {"r", "std_ratio", "p99_ratio", "takes"} and motion["takes"] == 3 and -1 <= motion["r"] <= 1
    assert best["warnings"] and "3 take(s)" in best["warnings"][0]  # 24 s of takes: flagged as thin
    rows = (root / "tuned" / "A" / "trials.csv").read_text().splitlines()
    assert rows[0].startswith("trial,state,dropout,lr,fold_1_gain,fold_2_gain") and len(rows) == 3
    shown = json.loads(a2f(root, "show", best["folds"][0][0], "--format", "json", check=True).stdout)["tune"]
    assert shown["settings"] == best["settings"] and shown["held_out_in_fold"] == 1 and shown["file"] == "tuned/A/best.json"
    assert (shown["cv_r"], shown["cv_std_ratio"]) == (motion["r"], motion["std_ratio"])
    b_before = (root / "tuned" / "B" / "best.json").read_bytes()
    _add(tmp_path, root, "A", 4, 99)
    second = a2f(root, "run", "tune", "-j", "2", check=True, timeout=600)
    assert _ran(second) == {"items": 2, "ran": 1}
    assert json.loads((root / "tuned" / "A" / "best.json").read_text())["takes"] == 4
    assert (root / "tuned" / "B" / "best.json").read_bytes() == b_before


def test_search_on_real_facegood_takes_never_folds_a_test_take(tmp_path, shared):
    fg = shared / "data" / "facegood-1114"
    root = _workspace(tmp_path, {})
    for n in (1, 2, 3, 4, 5):
        a2f(root, "add-take", "--solver", str(fg / "bs_value" / f"bs_value_1114_2_0{n}.npy"), "--channel-names",
            str(fg / "bs_name.npy"), "--rig", "facegood116", "--mouth", "mouth_suck_dl", "--fps", "30",
            "--audio", str(fg / "wav" / f"1114_2_0{n}.wav"), "--subset", "FG", "--take", f"1114_2_0{n}", check=True)
    a2f(root, "run", "tune", "--set", "tune.trials=1", check=True, timeout=600)
    best = json.loads((root / "tuned" / "FG" / "best.json").read_text())
    test = json.loads((root / "shards" / "_manifest.json").read_text())["splits"]["FG"]["test"]
    assert best["takes"] == 4 and best["minutes"] == pytest.approx(7.49, abs=0.05)
    assert best["warnings"] == ["a fold trains on 2 take(s) of 4: the estimate is pessimistic (more folds: the profile's tune.folds)"]
    assert sorted(t for f in best["folds"] for t in f) == sorted(f"FG/1114_2_0{n}" for n in (1, 2, 3, 4, 5) if f"FG/1114_2_0{n}" not in test)
    cv = best["cv"]
    assert len(cv["folds"]) == 2 and all(np.isfinite(f["ratio"]) and f["mean_pose_rmse"] > 0.02 for f in cv["folds"])
    assert best["default_cv"] == cv  # one trial: the profile's own settings, measured by the same folds


def test_on_the_ray_executor_ray_tune_runs_the_trials_as_tasks_and_finds_what_the_local_search_finds(tmp_path):
    pytest.importorskip("ray.tune", reason="ray[tune] is not installed (pip install -e .[ray])")
    from ray.cluster_utils import Cluster

    local = _workspace(tmp_path / "local", {"A": 4})
    nodes = {"num_cpus": 3, "object_store_memory": 80 * 2**20, "node_ip_address": "127.0.0.1", "include_dashboard": False}
    try:
        cluster = Cluster(initialize_head=True, head_node_args=nodes)
        cluster.wait_for_nodes()
    except Exception as exc:  # noqa: BLE001 - any reason Ray cannot start here
        pytest.skip(f"Ray cannot start a cluster here: {type(exc).__name__}: {exc}")
    try:
        remote = _workspace(tmp_path / "remote", {"A": 4})
        no_pruning = ["--set", "tune.pruner.warmup_epochs=99"]  # per-epoch pruning is the local search's alone
        a2f(local, "run", "tune", *no_pruning, check=True, timeout=600)
        a2f(remote, "run", "tune", "--executor", "ray", "--address", cluster.address, *no_pruning, check=True, timeout=600)
    finally:
        cluster.shutdown()
    log = (remote / "logs" / "tune@A.log").read_text()
    assert "Ray Tune: 2 trial(s) in batches of 2" in log and log.count("ran as a Ray task in pid") == 2
    ours = json.loads((local / "tuned" / "A" / "best.json").read_text())
    theirs = json.loads((remote / "tuned" / "A" / "best.json").read_text())
    assert theirs["settings"] == ours["settings"] and theirs["cv"] == ours["cv"] and theirs["trials"] == 2


def test_metrics_list_each_actors_chosen_settings_and_estimate():
    from training.metrics import flatten

    report = {"estimates": {"FG": {"cv": {"gain_mean": 0.101, "cv_r": 0.41, "cv_std_ratio": None},
                                   "settings": {"lr": 0.0012, "epochs": 7, "output_init": "mean"}}}}
    rows = flatten(report)
    assert rows[("tune", "FG", "cv gain")] == 0.101 and rows[("tune", "FG", "lr")] == 0.0012 and rows[("tune", "FG", "epochs")] == 7
    assert rows[("tune", "FG", "cv r")] == 0.41 and ("tune", "FG", "cv std_ratio") not in rows  # None is no figure
    assert ("tune", "FG", "output_init") not in rows  # text settings are not figures


def test_the_report_page_lists_every_trial_escaped(tmp_path):
    from training.estimates import read_estimates
    from training.site import tune_tables

    folder = tmp_path / "tuned" / "A"
    folder.mkdir(parents=True)
    best = {"actor": "<b>A", "model": "bilstm_attn_8", "searched": True, "trials": 2, "pruned": 1, "settings": {"lr": 0.002},
            "cv": {"folds": [{}, {}], "gain_mean": 0.1, "ratio_std": 0.01, "gain_min": 0.09, "gain_max": 0.11,
                   "motion": {"r": 0.41, "std_ratio": 0.66, "p99_ratio": 0.6, "takes": 3}},
            "default_cv": None, "takes": 3, "minutes": 1.2, "warnings": ["thin"], "fixed_by_actor": {}}
    (folder / "best.json").write_text(json.dumps(best))
    (folder / "trials.csv").write_text("trial,state,lr,gain_mean\n0,complete,0.003,0.05\n1,pruned,<i>,\n")
    page = tune_tables({"estimates": read_estimates(tmp_path / "tuned")})
    assert "&lt;b&gt;A" in page and "&lt;i&gt;" in page and "<i>" not in page and "10.0 % below the mean pose" in page
    assert page.count("<tr>") == 3 and "thin" in page and "median r 0.41 and std ratio 0.66" in page


def test_the_search_runs_for_facegood_whose_name_gives_no_size(tmp_path):
    root = _workspace(tmp_path, {"A": 3})
    a2f(root, "run", "tune", "--set", "tune.model=facegood", "--set", "tune.trials=1", check=True, timeout=600)
    best = json.loads((root / "tuned" / "A" / "best.json").read_text())
    assert best["model"] == "facegood_150" and best["searched"] and len(best["cv"]["folds"]) == 2
    assert all(np.isfinite(f["ratio"]) for f in best["cv"]["folds"])


def test_rmse_md_gives_the_chosen_settings_out_of_fold_motion_and_a_dash_for_an_older_best_json(tmp_path):
    from training.estimates import read_estimates
    from training.report import estimate_lines

    cv = {"folds": [{}, {}], "gain_mean": 0.1, "ratio_std": 0.01, "gain_min": 0.09, "gain_max": 0.11}
    for actor, extra in (("A", {"motion": {"r": 0.41, "std_ratio": 0.66, "p99_ratio": 0.6, "takes": 3}}), ("B", {}),
                         ("C", {"motion": {"r": "<b>", "std_ratio": True}}), ("D", {"motion": [0.4]})):
        (tmp_path / actor).mkdir()
        (tmp_path / actor / "best.json").write_text(json.dumps(
            {"actor": actor, "model": "bilstm_attn_8", "searched": True, "trials": 1, "pruned": 0, "settings": {},
             "cv": {**cv, **extra}, "default_cv": None, "takes": 3, "minutes": 6.0, "warnings": [], "fixed_by_actor": {}}))
    rows = [line for line in estimate_lines(read_estimates(tmp_path)) if line.startswith(("| A ", "| B ", "| C ", "| D "))]
    assert "| 0.4100, 0.6600 |" in rows[0] and all("| - |" in row for row in rows[1:])  # none, or not a number: a dash
