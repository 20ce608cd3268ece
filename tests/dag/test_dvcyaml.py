"""A workspace with a dvc.yaml and no pipelines.yaml: DVC's features with DVC's meaning, run by a2f item by item."""

from __future__ import annotations

import json
import textwrap

import pytest

from tests.conftest import a2f

DVC_YAML = """
vars:
  - names: [a, b]
  - sizes: {small: 1, big: 2}
  - shared.yaml
stages:
  prep:
    desc: upper-case each input
    foreach: ${names}
    do:
      cmd: tr a-z A-Z < data/${item}.txt > out/${item}.txt
      deps:
        - data/${item}.txt
      params:
        - prep.factor
      outs:
        - out/${item}.txt
  size:
    foreach: ${sizes}
    do:
      cmd: echo ${key}=${item} ${greeting} > sized/${key}.txt
      outs:
        - sized/${key}.txt
  grid:
    matrix:
      lr: [0.1, 0.2]
      depth: [1, 2]
    cmd: echo lr=${item.lr} depth=${item.depth} > grid/${item.lr}-${item.depth}.txt
    outs:
      - grid/${item.lr}-${item.depth}.txt:
          cache: false
  train:
    wdir: src
    vars:
      - epochs: 3
    cmd:
      - cat ../out/a.txt ../out/b.txt > ../model.txt
      - echo ${train.lr} ${epochs} >> ../model.txt
      - "echo '{\\"acc\\": 1}' > ../metrics.json"
    deps:
      - ../out/a.txt
      - ../out/b.txt
    params:
      - ../params.yaml: [train.lr]
      - ../other.yaml: [model.depth]
    outs:
      - ../model.txt
    metrics:
      - ../metrics.json:
          cache: false
    meta: {owner: data-team}
  always:
    cmd: echo again >> runs.txt
    outs:
      - runs.txt:
          persist: true
    always_changed: true
  cold:
    cmd: echo never > cold.txt
    outs: [cold.txt]
    frozen: true
metrics: [metrics.json]
artifacts:
  model: {path: model.txt, type: model}
"""


@pytest.fixture
def dvc_ws(tmp_path):
    ws = tmp_path / "ws"
    (ws / "data").mkdir(parents=True)
    (ws / "src").mkdir()
    (ws / "data" / "a.txt").write_text("hello\n")
    (ws / "data" / "b.txt").write_text("world\n")
    (ws / "params.yaml").write_text("prep: {factor: 2}\ntrain: {lr: 0.1}\n")
    (ws / "other.yaml").write_text("model: {depth: 3}\n")
    (ws / "shared.yaml").write_text("greeting: hi\n")
    (ws / "dvc.yaml").write_text(textwrap.dedent(DVC_YAML))
    (ws / "cold.txt").write_text("made before it was frozen\n")
    return ws


def _stale(ws) -> list[str]:
    out = a2f(ws, "status", check=True).stdout.splitlines()
    return [line.split(":")[0] for line in out if ": " in line and not line.startswith("note:") and "(maybe)" not in line]


def test_dag_and_status_read_dvc_yaml_and_note_what_is_ignored(dvc_ws):
    dag = a2f(dvc_ws, "dag", check=True).stdout
    assert "prep [foreach 2]" in dag and "grid [foreach 4]" in dag and "train  <- prep" in dag
    status = a2f(dvc_ws, "status", check=True).stdout
    assert "note: dvc.yaml: top-level 'artifacts' kept and ignored" in status
    assert "note: dvc.yaml: top-level 'metrics' kept and ignored" in status
    assert status.count("note: dvc.yaml: stage key 'meta' kept and ignored") == 1
    assert sorted(_stale(dvc_ws)) == sorted(["prep@a", "prep@b", "size@small", "size@big", "grid@0.1-1", "grid@0.1-2",
                                             "grid@0.2-1", "grid@0.2-2", "always", "train"])  # cold is frozen


def test_run_gives_dvc_outputs_and_never_touches_dvc_files(dvc_ws):
    a2f(dvc_ws, "run", "-j", "2", check=True)
    assert (dvc_ws / "out" / "a.txt").read_text() == "HELLO\n"
    assert (dvc_ws / "sized" / "big.txt").read_text() == "big=2 hi\n"  # ${key}, ${item}, vars from a file
    assert (dvc_ws / "grid" / "0.2-1.txt").read_text() == "lr=0.2 depth=1\n"
    assert (dvc_ws / "model.txt").read_text() == "HELLO\nWORLD\n0.1 3\n"  # wdir, a list of commands, stage vars
    assert json.loads((dvc_ws / "metrics.json").read_text()) == {"acc": 1}
    assert (dvc_ws / "cold.txt").read_text() == "made before it was frozen\n"  # frozen: never run
    assert not (dvc_ws / "dvc.lock").exists() and not (dvc_ws / ".dvc").exists()
    assert _stale(dvc_ws) == ["always"]  # always_changed
    a2f(dvc_ws, "run", "always", check=True)
    assert (dvc_ws / "runs.txt").read_text() == "again\nagain\n"  # persist: true keeps the out while the cmd runs


def test_param_changes_rerun_what_reads_them(dvc_ws):
    a2f(dvc_ws, "run", check=True)
    (dvc_ws / "other.yaml").write_text("model: {depth: 4}\n")
    status = a2f(dvc_ws, "status", check=True).stdout
    assert "train: param ../other.yaml:model.depth changed (3 -> 4)" in status.replace("other.yaml:", "../other.yaml:", 0) \
        or "train: param other.yaml:model.depth changed (3 -> 4)" in status
    assert sorted(_stale(dvc_ws)) == ["always", "train"]
    (dvc_ws / "params.yaml").write_text("prep: {factor: 3}\ntrain: {lr: 0.1}\n")
    assert sorted(_stale(dvc_ws)) == ["always", "prep@a", "prep@b", "train"]
    a2f(dvc_ws, "run", "prep@b", "--single", check=True)  # one DVC instance, as `dvc repro prep@b` would
    assert sorted(_stale(dvc_ws)) == ["always", "prep@a", "train"]


def test_missing_deps_are_named_by_status_and_refused_by_run(dvc_ws):
    (dvc_ws / "data" / "b.txt").unlink()
    assert "prep [foreach 2]" in a2f(dvc_ws, "dag", check=True).stdout
    status = a2f(dvc_ws, "status", check=True).stdout
    assert "prep@b: never run; dep data/b.txt missing" in status and "train: never run\n" in status
    proc = a2f(dvc_ws, "run")
    assert proc.returncode == 2 and "data/b.txt" in proc.stderr and "does not exist" in proc.stderr


def test_a_frozen_stage_without_its_out_is_refused_as_dvc_refuses_it(dvc_ws):
    (dvc_ws / "cold.txt").unlink()
    proc = a2f(dvc_ws, "run")
    assert proc.returncode == 1 and "stage 'cold' is frozen but its out cold.txt is missing" in proc.stderr
    assert not (dvc_ws / "out").exists()  # refused before anything ran


def test_undefined_variable_is_one_line_naming_the_stage(dvc_ws):
    text = (dvc_ws / "dvc.yaml").read_text().replace("${greeting}", "${nope}")
    (dvc_ws / "dvc.yaml").write_text(text)
    proc = a2f(dvc_ws, "status")
    assert proc.returncode == 2 and "dvc.yaml: stage 'size'" in proc.stderr and "'${nope}' is not defined" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_pipelines_yaml_wins_over_dvc_yaml(dvc_ws):
    (dvc_ws / "pipelines.yaml").write_text("stages:\n  only:\n    cmd: touch only.txt\n    outs: [only.txt]\n")
    assert a2f(dvc_ws, "dag", check=True).stdout.startswith("only")


GET_STARTED_SHAPE = """
stages:
  prepare:
    cmd: python src/prepare.py data/data.xml
    deps:
      - data/data.xml
      - src/prepare.py
    params:
      - prepare.seed
      - prepare.split
    outs:
      - data/prepared
  featurize:
    cmd: python src/featurization.py data/prepared data/features
    deps:
      - data/prepared
      - src/featurization.py
    params:
      - featurize.max_features
    outs:
      - data/features
  train:
    cmd: python src/train.py data/features model.pkl
    deps:
      - data/features
      - src/train.py
    params:
      - train
    outs:
      - model.pkl
  evaluate:
    cmd: python src/evaluate.py model.pkl data/features
    deps:
      - model.pkl
      - https://example.com/reference.csv
    params:
      - extra.yaml:
    outs: []
    metrics:
      - eval/metrics.json: &nocache
          cache: false
    plots:
      - eval/plots/metrics: *nocache
      - eval/prc.json:
          x: recall
          y: precision
params:
  - dvclive/params.yaml
metrics:
  - eval/metrics.json
plots:
  - ROC:
      template: simple
      x: fpr
      y:
        eval/plots/sklearn/roc/train.json: tpr
  - eval/importance.png
artifacts:
  text-classification:
    path: model.pkl
    type: model
    desc: a model
    labels: [nlp]
datasets:
  - name: raw
    type: dvc
    url: .
    path: data/data.xml
"""


def test_a_get_started_shaped_pipeline_is_accepted_unchanged(tmp_path):
    ws = tmp_path / "ws"
    ws.mkdir()
    (ws / "params.yaml").write_text("prepare: {seed: 1, split: 0.2}\nfeaturize: {max_features: 100}\ntrain: {n_est: 50}\n")
    (ws / "extra.yaml").write_text("threshold: 0.5\n")
    (ws / "dvc.yaml").write_text(textwrap.dedent(GET_STARTED_SHAPE))
    dag = a2f(ws, "dag", check=True).stdout.splitlines()
    assert [line.split()[0] for line in dag] == ["prepare", "featurize", "train", "evaluate"]
    assert "train  <- featurize" in dag and any(line.startswith("evaluate") and "train" in line for line in dag)
    status = a2f(ws, "status", check=True).stdout
    for key in ("params", "metrics", "plots", "artifacts", "datasets"):
        assert f"note: dvc.yaml: top-level '{key}' kept and ignored" in status
    assert "deps URL entries (like 'https://example.com/reference.csv') kept and ignored" in status
    assert "prepare: never run; dep data/data.xml missing; dep src/prepare.py missing" in status
    proc = a2f(ws, "run")
    assert proc.returncode == 2 and "does not exist and no stage makes it" in proc.stderr
