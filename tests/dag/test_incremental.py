"""Up-to-date checks: what reruns after each kind of change, and only that."""

from __future__ import annotations

import yaml

from tests.conftest import a2f
from tests.dag.conftest import runs


def test_first_run_runs_everything(ws):
    a2f(ws, "run", check=True)
    assert runs(ws) == ["copy@a", "copy@b", "report", "summary"]
    assert (ws / "report.txt").read_text().startswith("mode=short")


def test_second_run_runs_nothing(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    proc = a2f(ws, "run", check=True)
    assert runs(ws) == []
    assert "up to date" in proc.stderr
    assert "Everything is up to date." in a2f(ws, "status", check=True).stdout


def test_param_change_reruns_only_readers_and_downstream(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    (ws / "params.yaml").write_text((ws / "params.yaml").read_text().replace("mode: short", "mode: long"))
    status = a2f(ws, "status", check=True).stdout
    assert "report: param report.mode changed ('short' -> 'long')" in status
    assert "copy@" not in status
    a2f(ws, "run", check=True)
    assert runs(ws) == ["report"]


def test_upstream_param_change_reruns_downstream(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    (ws / "params.yaml").write_text((ws / "params.yaml").read_text().replace("factor: 2", "factor: 5"))
    a2f(ws, "run", check=True)
    assert runs(ws) == ["copy@a", "copy@b", "report", "summary"]


def test_dep_edit_reruns_that_item_and_downstream(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    (ws / "data" / "b" / "take.txt").write_text("beta, edited")
    assert "copy@b: dep data/b/ changed" in a2f(ws, "status", check=True).stdout
    a2f(ws, "run", check=True)
    assert runs(ws) == ["copy@b", "report", "summary"]


def test_unchanged_upstream_output_does_not_rerun_downstream(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    a2f(ws, "run", "--force", "--single", "summary", check=True)
    assert runs(ws) == ["summary"]
    a2f(ws, "run", check=True)
    assert runs(ws) == []


def test_new_foreach_item_runs_alone(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    (ws / "data" / "c").mkdir()
    (ws / "data" / "c" / "take.txt").write_text("gamma")
    assert "copy@c: never run" in a2f(ws, "status", check=True).stdout
    a2f(ws, "run", check=True)
    assert runs(ws) == ["copy@c", "report", "summary"]
    assert (ws / "copied" / "c" / "take.txt").read_text() == "gamma"


def test_removed_foreach_item_loses_its_outputs(ws):
    import shutil

    a2f(ws, "run", check=True)
    shutil.rmtree(ws / "data" / "b")
    assert "copy@b: item removed" in a2f(ws, "status", check=True).stdout
    a2f(ws, "run", check=True)
    assert not (ws / "copied" / "b").exists()
    lock = yaml.safe_load((ws / "pipelines.lock").read_text())
    assert set(lock["stages"]["copy"]["items"]) == {"a"}


def test_code_change_reruns_stages_of_that_module(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    (ws / "steps.py").write_text((ws / "steps.py").read_text() + "\n# touched\n")
    assert "code changed: steps.py" in a2f(ws, "status", check=True).stdout


def test_modified_output_is_rebuilt(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    (ws / "report.txt").write_text("tampered")
    assert "report: out report.txt modified" in a2f(ws, "status", check=True).stdout
    a2f(ws, "run", check=True)
    assert runs(ws) == ["report"]
    assert (ws / "report.txt").read_text().startswith("mode=short")


def test_set_override_is_recorded_in_the_lock(ws):
    a2f(ws, "run", "--set", "report.mode=full", check=True)
    lock = yaml.safe_load((ws / "pipelines.lock").read_text())
    assert lock["stages"]["report"]["params"] == {"report.mode": "full"}
    assert lock["stages"]["report"]["overrides"] == {"report.mode": "full"}
    assert "report: param report.mode changed ('full' -> 'short')" in a2f(ws, "status", check=True).stdout


def test_target_runs_its_upstream_only(ws):
    a2f(ws, "run", "summary", check=True)
    assert runs(ws) == ["copy@a", "copy@b", "summary"]
    assert not (ws / "report.txt").exists()


def test_single_item_target(ws):
    a2f(ws, "run", "--single", "copy@b", check=True)
    assert runs(ws) == ["copy@b"]


def test_downstream_runs_target_and_after(ws):
    a2f(ws, "run", check=True)
    runs(ws)
    a2f(ws, "run", "--force", "--downstream", "summary", check=True)
    assert runs(ws) == ["report", "summary"]


def test_dry_run_runs_nothing(ws):
    proc = a2f(ws, "run", "--dry-run", check=True)
    assert "copy@a: never run" in proc.stdout
    assert runs(ws) == [] and not (ws / "pipelines.lock").exists()


def test_code_version_follows_other_project_packages_and_their_data(ws):
    """Editing a module of another package the stage imports, or a data file of it, makes the stage stale."""
    lib = ws / "chanlib"
    (lib / "data").mkdir(parents=True)
    (lib / "__init__.py").write_text("from .order import ORDER\n")
    (lib / "order.py").write_text("ORDER = 1\n")
    (lib / "data" / "channels.csv").write_text("index,name\n0,JawOpen\n")
    (ws / "steps.py").write_text("import chanlib\n" + (ws / "steps.py").read_text())
    a2f(ws, "run", check=True)
    runs(ws)
    assert "up to date" in a2f(ws, "status", check=True).stdout
    (lib / "order.py").write_text("ORDER = 2\n")
    assert "code changed: chanlib/order.py" in a2f(ws, "status", check=True).stdout
    a2f(ws, "run", check=True)
    runs(ws)
    (lib / "data" / "channels.csv").write_text("index,name\n0,JawClose\n")
    status = a2f(ws, "status", check=True).stdout
    assert "code changed: chanlib/data/channels.csv" in status and "copy@a" in status
