"""The pretrain stage: a synthetic corpus whose mouth follows its speech, a start that carries all but the output
layer, and networks of the pipeline that start from it."""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import replace

import numpy as np
import pytest
import torch
import yaml

from capture import channels as C
from capture.sim.corpus import corpus_take
from dataset.features.mfcc import FeatureParams
from tests.conftest import a2f
from tests.training.test_tune import TINY, TINY_TUNE, _add
from training import checkpoint as ckpt
from training.models.nets import build, start_from
from training.pretrain import DEFAULTS, corpus, spec

PROFILE = {"train": {"profile": "p", "profiles": {"p": {"lr": 0.001}}}}


def _params(pretrain) -> dict:
    return {"train": {"profile": "p", "profiles": {"p": {"pretrain": pretrain}}}}


@pytest.mark.parametrize("pretrain, message", [
    ({"minute": 3}, "train.profiles.p.pretrain.minute: unknown key"),
    ({"models": ["hmm"]}, "pretrain.models: 'hmm' is not a network of kind bilstm_attn or lstm with its size"),
    ({"models": ["lstm"]}, "pretrain.models: 'lstm' is not a network of kind bilstm_attn or lstm with its size"),
    ({"models": "bilstm_attn_8"}, "pretrain.models: expected a list"),
    ({"language": "xx"}, "pretrain.language: 'xx' is not a corpus language (en, cmn or mix"),
    ({"band_hz": 50}, "pretrain.band_hz: 50 is not a number in 1000-22050 (or null)"),
    ({"epochs": 0}, "pretrain.epochs: 0 is not a whole number >= 1"),
    ("yes", "train.profiles.p.pretrain: expected a mapping"),
])
def test_a_bad_pretrain_setting_is_one_line_naming_the_field(pretrain, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        spec(_params(pretrain))


def test_no_pretrain_setting_pretrains_nothing():
    assert spec(PROFILE) == DEFAULTS and spec(PROFILE)["models"] == []


@pytest.mark.parametrize("language", ["en", "cmn"])
def test_the_corpus_mouth_opens_with_the_speech_energy(language):
    take = corpus_take(language, 1, 0)
    hop = take.rate // 30
    n = min(len(take.curves), len(take.audio) // hop)
    energy = np.sqrt((take.audio[: n * hop].reshape(n, hop) ** 2).mean(axis=1))
    jaw = take.curves[:n, C.index_of("JawOpen")]
    assert 40 < len(take.audio) / take.rate < 50 and take.recorded.sum() == len(C.region_names("lower"))
    assert np.corrcoef(np.log(energy + 1e-4), jaw)[0, 1] > 0.4  # the mouth opens where the voice is loud
    assert not take.curves[:, ~take.recorded].any()  # the upper face is not driven


def test_the_corpus_is_the_same_bytes_for_the_same_settings_and_holds_no_energy_above_its_band():
    s = {**DEFAULTS, "minutes": 1.5, "language": "mix"}
    first, again = corpus(s, FeatureParams()), corpus(s, FeatureParams())
    assert [t.take for t in first] == ["corpus/en-000", "corpus/cmn-001"]
    assert all(np.array_equal(a.features, b.features) and np.array_equal(a.targets, b.targets) for a, b in zip(first, again))
    wide = corpus({**s, "band_hz": None}, FeatureParams(n_mfcc=40, n_mels=40, deltas=0))
    narrow = corpus({**s, "band_hz": 4000.0}, FeatureParams(n_mfcc=40, n_mels=40, deltas=0))
    assert not np.allclose(wide[0].features, narrow[0].features)
    assert np.array_equal(wide[0].targets, narrow[0].targets)  # the band changes what is heard, not the face


def test_a_start_carries_every_weight_but_the_output_layer_across_rigs():
    torch.manual_seed(0)
    pretrained = build("bilstm_attn", 39, 8, n_out=51, window=16)
    torch.manual_seed(1)
    fresh = build("bilstm_attn", 39, 8, n_out=116, window=16)
    before = {k: v.clone() for k, v in fresh.state_dict().items()}
    assert start_from(fresh, pretrained.state_dict()) == ["out.weight", "out.bias"]
    for name, value in fresh.state_dict().items():
        if name.startswith("out.") or name not in dict(fresh.named_parameters()):
            assert torch.equal(value, before[name]), name  # the rig's own layer and buffers stay fresh
        else:
            assert torch.equal(value, pretrained.state_dict()[name]), name
    other = build("bilstm_attn", 39, 8, n_out=116, window=32)  # another window: its attention prior does not fit
    assert start_from(other, pretrained.state_dict()) == ["position", "out.weight", "out.bias"]


def _workspace(tmp_path, pretrain: dict | None):
    root = tmp_path / "ws"
    a2f(tmp_path, "init", str(root), "--no-simulator", check=True)
    params = yaml.safe_load((root / "params.yaml").read_text())
    params["tune"] = {**TINY_TUNE, "trials": 1}
    params["train"]["profile"] = "tiny"
    params["train"]["profiles"]["tiny"] = {**TINY, "models": ["bilstm_attn_8"], **({"pretrain": pretrain} if pretrain else {})}
    params["train"]["actors"] = {}
    params["qa"]["min_offset_z"] = None  # 8 s takes are too short for a confident sync check
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    for i in range(4):
        _add(tmp_path, root, "A", i, i)
    return root


def test_the_pipelines_networks_start_from_the_pretrained_one_and_record_it(tmp_path):
    root = _workspace(tmp_path, {"models": ["bilstm_attn_8"], "minutes": 1.5, "epochs": 1, "language": "en"})
    a2f(root, "run", "train", "-j", "2", check=True, timeout=600)
    start = root / "pretrained" / "bilstm_attn_8" / "best.pt"
    done = json.loads((root / "pretrained" / "pretrain.json").read_text())
    assert done["corpus"]["takes"] == 2 and set(done["models"]) == {"bilstm_attn_8"} and done["language"] == "en"
    summary = json.loads((root / "models" / "A" / "bilstm_attn_8" / "summary.json").read_text())
    assert summary["pretrained"] == {"model": "bilstm_attn_8", "sha256": hashlib.sha256(start.read_bytes()).hexdigest()}
    assert ckpt.load(root / "models" / "A" / "bilstm_attn_8" / "best.pt")["pretrained"] == summary["pretrained"]
    assert "every fold starts from the pretrained bilstm_attn_8" in (root / "logs" / "tune@A.log").read_text()


def test_without_pretrain_models_the_stage_writes_its_record_and_networks_start_fresh(tmp_path):
    root = _workspace(tmp_path, None)
    a2f(root, "run", "train", "-j", "2", check=True, timeout=600)
    assert json.loads((root / "pretrained" / "pretrain.json").read_text())["models"] == {}
    assert "pretrained" not in json.loads((root / "models" / "A" / "bilstm_attn_8" / "summary.json").read_text())


def test_a_run_from_a_start_differs_from_a_fresh_one_and_resumes_as_if_unbroken(tmp_path, tiny_shards):
    from dataset.shards.loader import load_takes
    from training.trainer import TrainConfig, train

    takes = load_takes(tiny_shards, ["F1"], "train")
    cfg = TrainConfig(model="bilstm_attn", hidden=8, epochs=2, lr=1e-3, window=16, threads=1, patience=5)
    train(replace(cfg, epochs=1), takes, [], tmp_path / "pre", keep_last=True, log=lambda _m: None)
    start = tmp_path / "pre" / "best.pt"
    said: list[str] = []
    train(cfg, takes, [], tmp_path / "from", keep_last=True, log=said.append, start=start, stop_after_epochs=1)
    assert any(line.startswith("started from the pretrained pre:") for line in said)
    said.clear()
    train(cfg, takes, [], tmp_path / "from", keep_last=True, log=said.append, start=start)  # killed, then resumed
    assert not any("started from" in line for line in said) and any("resumed" in line for line in said)
    train(cfg, takes, [], tmp_path / "whole", keep_last=True, log=lambda _m: None, start=start)
    train(cfg, takes, [], tmp_path / "fresh", keep_last=True, log=lambda _m: None)
    a, whole, b = (ckpt.load(tmp_path / f / "best.pt")["model"]["lstm.weight_ih_l0"] for f in ("from", "whole", "fresh"))
    assert torch.equal(a, whole) and not torch.equal(a, b)  # a killed run from a start ends as an unbroken one


def test_the_corpus_never_speaks_a_simulated_takes_script_nor_in_a_performers_voice():
    from capture.sim.corpus import languages
    from capture.sim.performer import ACTORS, speak

    for seed in (0, 1):  # take 0 with seed 0 or 1: what capture.seed 0 or 1 gives F1/sim-000 to read
        take = corpus_take("en", 0, seed)
        assert len(take.text) > 3 and not set(take.text) & set(speak("F1", 45.0, seed, 0)[3])
    performers = {a[1].name for a in ACTORS.values()}
    assert not performers & {v[0] for spec in languages().values() for v in spec["voices"]}


def test_the_report_says_which_actors_folds_started_from_a_pretrained_network(tmp_path):
    from training.estimates import read_estimates
    from training.report import estimate_lines

    doc = {"actor": "A|B", "model": "bilstm_attn_8", "searched": True, "trials": 1, "pruned": 0, "settings": {},
           "takes": 3, "minutes": 0.4, "warnings": [], "pretrained": {"model": "bilstm_attn_8", "sha256": "0" * 64}}
    (tmp_path / "A").mkdir()
    (tmp_path / "A" / "best.json").write_text(json.dumps(doc))
    (tmp_path / "C").mkdir()
    (tmp_path / "C" / "best.json").write_text(json.dumps({**doc, "actor": "C", "pretrained": ["not", "a", "record"]}))
    lines = estimate_lines(read_estimates(tmp_path))
    assert "- A\\|B: every fold's network started from the pretrained bilstm\\_attn\\_8 (the pretrain stage), as the " \
           "actor's trained network of that kind and size did" in lines
    assert not any(line.startswith("- C:") for line in lines)
