"""Each bad pipelines.yaml gives one line naming the stage and key, exit 2, and runs nothing."""

from __future__ import annotations

import textwrap

import pytest

from tests.conftest import a2f
from tests.dag.conftest import runs

BASE = '''
  ok:
    call: steps:report
    deps: [data/a/take.txt]
    params: [report.mode]
    outs: [ok.txt]
'''

CASES = {
    "unknown key": ('''
  x:
    call: steps:copy
    outz: [y/]
''', "stage 'x': key 'outz': unknown key"),
    "cycle": ('''
  x:
    call: steps:summary
    deps: [y.txt]
    outs: [x.txt]
  y:
    call: steps:summary
    deps: [x.txt]
    outs: [y.txt]
''', "cycle between stages: x -> y -> x"),
    "missing dep": ('''
  x:
    call: steps:summary
    deps: [nowhere/]
    outs: [x.txt]
''', "stage 'x': key 'deps': 'nowhere/' does not exist and no stage makes it"),
    "two stages, one out": ('''
  x:
    call: steps:summary
    deps: [data/]
    outs: [ok.txt]
''', "stage 'x': key 'outs': 'ok.txt' overlaps 'ok.txt', an out of stage 'ok'"),
    "item without foreach": ('''
  x:
    call: steps:summary
    deps: ["data/${item}/"]
    outs: [x.txt]
''', "stage 'x': key 'deps': '${item}' used but the stage has no foreach"),
    "unknown param": ('''
  x:
    call: steps:summary
    deps: [data/]
    params: [report.mood]
    outs: [x.txt]
''', "stage 'x': key 'params': unknown param 'report.mood' (did you mean 'report.mode'?)"),
    "out outside workspace": ('''
  x:
    call: steps:summary
    deps: [data/]
    outs: [../escape.txt]
''', "stage 'x': key 'outs': path '../escape.txt' is outside the workspace"),
    "absolute out": ('''
  x:
    call: steps:summary
    deps: [data/]
    outs: [/tmp/escape.txt]
''', "stage 'x': key 'outs': path '/tmp/escape.txt' is absolute"),
    "unknown module": ('''
  x:
    call: nosuchpkg.mod:run
    outs: [x.txt]
''', "stage 'x': key 'call': module 'nosuchpkg.mod' not found"),
    "foreach out without item": ('''
  x:
    call: steps:copy
    foreach: [a, b]
    deps: ["data/${item}/"]
    outs: [same/]
''', "stage 'x': key 'outs': 'same/' has no ${item}"),
    "both call and cmd": ('''
  x:
    call: steps:copy
    cmd: echo hi
    outs: [x.txt]
''', "stage 'x': key 'call': give exactly one of 'call'"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_spec_is_one_line_exit_2_and_runs_nothing(ws, case):
    body, message = CASES[case]
    (ws / "pipelines.yaml").write_text("stages:" + textwrap.dedent(BASE).replace("\n", "\n  ").rstrip() + "\n" + body)
    proc = a2f(ws, "run")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert "pipelines.yaml" in lines[0]
    assert runs(ws) == [] and not (ws / "ok.txt").exists()


def test_invalid_yaml_names_line(ws):
    (ws / "pipelines.yaml").write_text("stages:\n  x:\n    deps: [a, b\n")
    proc = a2f(ws, "status")
    assert proc.returncode == 2 and "pipelines.yaml: line" in proc.stderr


def test_unknown_target(ws):
    proc = a2f(ws, "run", "reprot")
    assert proc.returncode == 2 and "unknown stage 'reprot' (did you mean 'report'?)" in proc.stderr


def test_bad_set_override(ws):
    proc = a2f(ws, "run", "--set", "report.mood=x")
    assert proc.returncode == 2 and "--set report.mood: no such param" in proc.stderr


def test_no_workspace(tmp_path):
    proc = a2f(tmp_path, "status")
    assert proc.returncode == 2 and "no pipelines.yaml here" in proc.stderr
