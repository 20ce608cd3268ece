"""A temporary override never deletes data: removed items' outputs go only with --prune or a removal in the files."""

from __future__ import annotations

import json
import sys

import yaml

from tests.conftest import a2f

WRITE = "import sys, pathlib; pathlib.Path('out', sys.argv[1] + '.txt').write_text(sys.argv[1])"


def _ws(tmp_path):
    (tmp_path / "pipelines.yaml").write_text(
        "stages:\n  make:\n"
        f"    cmd: {json.dumps(f'{sys.executable} -c {json.dumps(WRITE)} ${{item}}')}\n"
        "    foreach: {param: items}\n"
        '    outs: ["out/${item}.txt"]\n')
    (tmp_path / "params.yaml").write_text("items: [a, b, c]\n")
    (tmp_path / "out").mkdir()
    a2f(tmp_path, "run", check=True)
    return tmp_path


def _items(ws):
    return set(yaml.safe_load((ws / "pipelines.lock").read_text())["stages"]["make"]["items"])


def test_set_that_shrinks_a_foreach_keeps_the_other_outputs(tmp_path):
    ws = _ws(tmp_path)
    status = a2f(ws, "status", "--set", "items=[a]", check=True).stdout
    assert "make@b (maybe): item removed: its outputs are kept (a2f run --prune deletes them)" in status
    a2f(ws, "run", "--set", "items=[a]", check=True)
    assert sorted(p.name for p in (ws / "out").iterdir()) == ["a.txt", "b.txt", "c.txt"] and _items(ws) == {"a", "b", "c"}
    a2f(ws, "run", "--set", "items=[a]", "--prune", check=True)
    assert sorted(p.name for p in (ws / "out").iterdir()) == ["a.txt"] and _items(ws) == {"a"}


def test_removal_in_the_params_file_deletes(tmp_path):
    ws = _ws(tmp_path)
    (ws / "params.yaml").write_text("items: [a, c]\n")
    assert "make@b: item removed: its outputs will be deleted" in a2f(ws, "status", check=True).stdout
    a2f(ws, "run", check=True)
    assert not (ws / "out" / "b.txt").exists() and _items(ws) == {"a", "c"}


def test_status_and_run_of_one_item_agree_on_removed_items(tmp_path):
    ws = _ws(tmp_path)
    (ws / "params.yaml").write_text("items: [a, c]\n")
    assert "make@b" not in a2f(ws, "status", "make@a", check=True).stdout
    a2f(ws, "run", "make@a", check=True)
    assert (ws / "out" / "b.txt").exists() and _items(ws) == {"a", "b", "c"}


def test_a_removed_item_deletes_only_its_declared_outs_whatever_the_lock_says(tmp_path):
    """The lock is a record that may come from elsewhere: a removed item's entry naming params.yaml, a source
    folder or another stage's file deletes none of them, only what the stage's out templates describe."""
    ws = _ws(tmp_path)
    (ws / "src").mkdir()
    (ws / "src" / "keep.py").write_text("x = 1\n")
    doc = yaml.safe_load((ws / "pipelines.lock").read_text())
    entry = doc["stages"]["make"]["items"]["b"]
    entry["outs"] = entry["outs"] + [{"path": p, "hash": "0" * 16} for p in ("params.yaml", "src/", "pipelines.yaml")]
    (ws / "pipelines.lock").write_text(yaml.safe_dump(doc, sort_keys=False))
    (ws / "params.yaml").write_text("items: [a, c]\n")
    a2f(ws, "run", check=True)
    assert not (ws / "out" / "b.txt").exists() and _items(ws) == {"a", "c"}
    assert (ws / "src" / "keep.py").is_file() and (ws / "params.yaml").is_file() and (ws / "pipelines.yaml").is_file()
