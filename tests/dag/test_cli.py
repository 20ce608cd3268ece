"""CLI commands around the runner: init, dag, params, logs."""

from __future__ import annotations

import yaml

from tests.conftest import a2f


def test_init_writes_a_workspace_usable_from_anywhere(tmp_path):
    target = tmp_path / "new"
    proc = a2f(tmp_path, "init", str(target))
    assert proc.returncode == 0, proc.stderr
    assert (target / "pipelines.yaml").is_file() and (target / "params.yaml").is_file()
    dag = a2f(target, "dag", check=True).stdout
    stages = [line.split()[0] for line in dag.splitlines()]
    assert stages[0] == "fixtures" and stages.index("capture") < stages.index("import") < stages.index("train")
    again = a2f(tmp_path, "init", str(target))
    assert again.returncode == 2 and "already exists" in again.stderr


def test_dag_renders_mermaid_and_dot(ws):
    mermaid = a2f(ws, "dag", "--mermaid", check=True).stdout
    assert "copy --> summary" in mermaid and "summary --> report" in mermaid
    dot = a2f(ws, "dag", "--dot", check=True).stdout
    assert '"copy" -> "summary";' in dot


def test_params_shows_overrides(ws):
    out = a2f(ws, "params", "--set", "scale.factor=7", check=True).stdout
    assert yaml.safe_load(out)["scale"]["factor"] == 7


def test_each_item_logs_to_its_own_file(ws):
    a2f(ws, "run", check=True)
    assert sorted(p.name for p in (ws / "logs").iterdir()) == ["copy@a.log", "copy@b.log", "report.log", "summary.log"]
