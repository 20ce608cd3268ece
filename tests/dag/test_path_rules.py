"""Paths from specifications written by others: names never write outside, outputs never cover a2f's own state,
only regular files and folders inside the workspace (or declared external deps, read as they lie) are hashed."""

from __future__ import annotations

import json
import os

import pytest

from tests.conftest import a2f


def dvc_repo(root, stages: dict, files: dict | None = None):
    """A DVC repository at `root` with one dvc.yaml (written as JSON: every name exactly as given)."""
    root.mkdir(parents=True)
    (root / ".dvc").mkdir()
    (root / "dvc.yaml").write_text(json.dumps({"stages": stages}))
    for rel, text in (files or {}).items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def one_line(proc, *parts: str, code: int = 2) -> None:
    """The command failed with `code` in one error line (the last of stderr; a run's progress lines may precede it)
    holding every part."""
    assert proc.returncode == code, proc.stdout + proc.stderr
    lines = proc.stderr.splitlines()
    assert "Traceback" not in proc.stderr and [i for i, t in enumerate(lines) if "error" in t] == [len(lines) - 1], proc.stderr
    assert "up to date" not in proc.stderr, proc.stderr
    for part in parts:
        assert part in lines[-1], proc.stderr


# ---- 6: names that become paths ------------------------------------------------------------------------------------

def test_a_stage_named_to_climb_out_logs_inside_logs(tmp_path):
    ws = dvc_repo(tmp_path / "a" / "b" / "ws", {"../../outside/x": {"cmd": "echo ran > ran.txt", "outs": ["ran.txt"]}})
    a2f(ws, "run", check=True)
    assert not (tmp_path / "a" / "b" / "outside").exists() and not (tmp_path / "a" / "outside").exists()
    assert [p.name for p in (ws / "logs").iterdir()] == ["%2E.+..+outside+x.log"]


def test_items_of_two_stages_never_share_a_log(tmp_path):
    ws = dvc_repo(tmp_path / "ws", {
        "a-b": {"foreach": ["c"], "do": {"cmd": "echo 1 > one.txt", "outs": ["one.txt"]}},
        "a": {"foreach": ["b-c"], "do": {"cmd": "echo 2 > two.txt", "outs": ["two.txt"]}}})
    a2f(ws, "run", check=True)
    assert sorted(p.name for p in (ws / "logs").iterdir()) == ["a-b@c.log", "a@b-c.log"]


def test_an_item_key_with_a_dotdot_part_is_refused(ws):
    (ws / "pipelines.yaml").write_text('stages:\n  s:\n    cmd: "true"\n    foreach: ["../x"]\n'
                                       '    outs: ["a/b/${item}.txt"]\n')
    one_line(a2f(ws, "status"), "pipelines.yaml: stage 's': key 'foreach': item key '../x' has a '.' or '..' part")


# ---- 7: outputs over a2f's state, records and specifications -------------------------------------------------------

@pytest.mark.parametrize("out", [".a2f", ".a2f/hashcache.json", "pipelines.lock", "logs/", "params.yaml",
                                 "pipelines.yaml", ".git/", ".dvc/config"])
def test_an_out_over_a2f_state_is_refused(ws, out):
    text = (ws / "pipelines.yaml").read_text()
    (ws / "pipelines.yaml").write_text(text + f'  bad:\n    cmd: "true"\n    outs: ["{out}"]\n')
    one_line(a2f(ws, "status"), f"pipelines.yaml: stage 'bad': key 'outs': '{out}' would overwrite")


def test_a_dvc_out_holding_another_dvc_yaml_is_refused(tmp_path):
    ws = dvc_repo(tmp_path / "ws", {"s": {"cmd": "true", "outs": ["sub/"]}},
                  {"sub/dvc.yaml": "stages:\n  t:\n    cmd: 'true'\n"})
    one_line(a2f(ws, "status"), "dvc.yaml: stage 's': key 'outs': 'sub/' would overwrite 'sub/dvc.yaml'")


def test_a_dvc_out_over_the_state_folder_never_runs(tmp_path):
    ws = dvc_repo(tmp_path / "ws", {"s": {"cmd": "mkdir -p .a2f", "outs": [".a2f"]}})
    one_line(a2f(ws, "run"), "dvc.yaml: stage 's': key 'outs': '.a2f' would overwrite '.a2f'")
    assert not (ws / ".a2f").exists()


# ---- 8: deps that never end, block, or lie outside -------------------------------------------------------------------

def _dep_folder_ws(tmp_path, make) -> object:
    ws = dvc_repo(tmp_path / "ws", {"s": {"cmd": "ls data > list.txt", "deps": ["data/"], "outs": ["list.txt"]}},
                  {"data/a.txt": "a\n"})
    make(ws / "data" / "bad")
    return ws


def test_a_link_to_dev_zero_in_a_dep_folder_is_one_line(tmp_path):
    ws = _dep_folder_ws(tmp_path, lambda p: p.symlink_to("/dev/zero"))
    one_line(a2f(ws, "status", timeout=60), "data/bad: a character device, not a regular file or folder")


def test_a_fifo_in_a_dep_folder_is_one_line(tmp_path):
    ws = _dep_folder_ws(tmp_path, lambda p: os.mkfifo(p))
    one_line(a2f(ws, "run", timeout=60), "failed: s: data/bad: a FIFO, not a regular file or folder", code=1)


def test_a_link_to_a_file_outside_in_a_dep_folder_is_refused(tmp_path):
    ws = _dep_folder_ws(tmp_path, lambda p: p.symlink_to("/etc/passwd"))
    one_line(a2f(ws, "run"), "failed: s: data/bad: a symlink to /etc/passwd, outside the workspace: not followed", code=1)
    assert not (ws / "list.txt").exists()


def test_a_dep_that_is_itself_a_link_out_is_refused(tmp_path):
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "x.txt").write_text("x\n")
    ws = dvc_repo(tmp_path / "ws", {"s": {"cmd": "cat data/x.txt > o.txt", "deps": ["data/x.txt"], "outs": ["o.txt"]},
                                    "t": {"cmd": "ls more > p.txt", "deps": ["more"], "outs": ["p.txt"]}})
    (ws / "data").mkdir()
    (ws / "data" / "x.txt").symlink_to(tmp_path / "elsewhere" / "x.txt")
    (ws / "more").symlink_to(tmp_path / "elsewhere")
    one_line(a2f(ws, "status"), "data/x.txt: a symlink to", "outside the workspace: not followed")
    one_line(a2f(ws, "run", "t"), "failed: t: more: a symlink to", "outside the workspace: not followed", code=1)
    assert not (ws / "o.txt").exists() and not (ws / "p.txt").exists()


# ---- 9: a2f's state folder behind a link ---------------------------------------------------------------------------------

def test_a_linked_state_folder_is_refused_and_nothing_is_written_through_it(ws, tmp_path):
    (tmp_path / "elsewhere").mkdir()
    (ws / ".a2f").symlink_to(tmp_path / "elsewhere")
    one_line(a2f(ws, "status"), ".a2f: a symlink", "a2f keeps its state inside the workspace")
    one_line(a2f(ws, "run"), ".a2f: a symlink")
    assert list((tmp_path / "elsewhere").iterdir()) == []


# ---- DVC's external deps: declared outside, read as they lie ---------------------------------------------------------

def _external_ws(tmp_path, dep: str):
    (tmp_path / "ext").mkdir()
    (tmp_path / "ext" / "x.txt").write_text("outside\n")
    return dvc_repo(tmp_path / "ws", {"s": {"cmd": f"cat {dep} > o.txt", "deps": [dep], "outs": ["o.txt"]}})


def test_an_external_dep_is_hashed_and_a_change_reruns(tmp_path):
    ws = _external_ws(tmp_path, "../ext/x.txt")
    a2f(ws, "run", check=True)
    assert (ws / "o.txt").read_text() == "outside\n" and (tmp_path / "ext" / "x.txt").read_text() == "outside\n"
    assert "up to date" in a2f(ws, "status", check=True).stdout
    (tmp_path / "ext" / "x.txt").write_text("changed\n")
    assert "dep ../ext/x.txt changed" in a2f(ws, "status", check=True).stdout


def test_an_external_dep_behind_a_link_is_refused(tmp_path):
    ws = _external_ws(tmp_path, "../linked/x.txt")
    (tmp_path / "linked").symlink_to(tmp_path / "ext")
    one_line(a2f(ws, "run"), "failed: s: ../linked/x.txt: an external dep behind a symlink: not followed", code=1)


def test_a_link_inside_an_external_dep_folder_is_refused(tmp_path):
    ws = _external_ws(tmp_path, "../ext/")
    (tmp_path / "ext" / "in.txt").symlink_to(ws / "dvc.yaml")
    one_line(a2f(ws, "status"), "../ext/in.txt: a symlink inside an external dep: not followed")


def test_an_external_dep_holding_the_workspace_is_refused(tmp_path):
    ws = _external_ws(tmp_path, "../")
    one_line(a2f(ws, "status"), "dvc.yaml: stage 's': key 'deps': '../' holds the workspace")


# ---- names in the console: shown escaped, one line each ----------------------------------------------------------------

@pytest.mark.parametrize("name", ["new\nline", "bidi\u202eevil", "tab\there", "del\x7f", "sep\u2028x"])
def test_stage_names_and_item_keys_are_shown_escaped_in_run_status_and_dag(tmp_path, name):
    from dag.errors import printable

    ws = dvc_repo(tmp_path / "ws", {name: {"cmd": "echo 1 > one.txt", "outs": ["one.txt"]},
                                    "s": {"foreach": [name], "do": {"cmd": "echo 2 > two.txt", "outs": ["two.txt"]}}})
    status = a2f(ws, "status", check=True).stdout
    run = a2f(ws, "run", check=True).stderr
    graph = a2f(ws, "dag", "--items", check=True).stdout + a2f(ws, "dag", check=True).stdout
    for said in (status, run, graph):
        assert said.replace("\n", "").isprintable(), said
        assert printable(name) in said and f"s@{printable(name)}" in said, said


def test_an_absolute_external_dep_is_hashed_and_a_change_reruns(tmp_path):
    (tmp_path / "ext").mkdir()
    (tmp_path / "ext" / "x.txt").write_text("outside\n")
    dep = str(tmp_path / "ext" / "x.txt")
    ws = dvc_repo(tmp_path / "ws", {"s": {"cmd": f"cat {dep} > o.txt", "deps": [dep], "outs": ["o.txt"]}})
    a2f(ws, "run", check=True)
    assert (ws / "o.txt").read_text() == "outside\n"
    (tmp_path / "ext" / "x.txt").write_text("changed\n")
    assert f"dep {dep} changed" in a2f(ws, "status", check=True).stdout


@pytest.mark.parametrize("plant", ["link_file", "link_folder", "fifo"])
def test_a_log_planted_as_a_link_or_fifo_is_never_written_through(tmp_path, plant):
    target = tmp_path / "victim.txt"
    target.write_text("keep me\n")
    ws = dvc_repo(tmp_path / "ws", {"s": {"cmd": "echo ran > ran.txt", "outs": ["ran.txt"]}})
    if plant == "link_folder":
        (ws / "logs").symlink_to(tmp_path)
        (tmp_path / "s.log").write_text("keep me too\n")
    else:
        (ws / "logs").mkdir()
        (ws / "logs" / "s.log").symlink_to(target) if plant == "link_file" else os.mkfifo(ws / "logs" / "s.log")
    proc = a2f(ws, "run", timeout=60)
    one_line(proc, "failed: s: ", code=1)
    assert target.read_text() == "keep me\n" and not (ws / "ran.txt").exists()
    assert plant != "link_folder" or (tmp_path / "s.log").read_text() == "keep me too\n"


def test_an_out_over_the_take_catalog_is_refused(ws):
    text = (ws / "pipelines.yaml").read_text()
    (ws / "pipelines.yaml").write_text(text + '  bad:\n    cmd: "true"\n    outs: [catalog.yaml]\n')
    one_line(a2f(ws, "status"), "key 'outs': 'catalog.yaml' would overwrite 'catalog.yaml'")
