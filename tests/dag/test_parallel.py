"""-j N runs independent stages at the same time; --keep-going goes on past a failure."""

from __future__ import annotations

import textwrap

from tests.conftest import a2f
from tests.dag.conftest import runs

PAIR = '''
stages:
  a:
    call: steps:rendezvous
    outs: [a.txt]
  b:
    call: steps:rendezvous
    outs: [b.txt]
'''


def test_two_independent_stages_run_at_once(ws):
    (ws / "pipelines.yaml").write_text(textwrap.dedent(PAIR))
    proc = a2f(ws, "run", "-j", "2", timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert (ws / "a.txt").read_text() == "a" and (ws / "b.txt").read_text() == "b"


def test_keep_going_runs_what_does_not_need_the_failure(ws):
    text = (ws / "pipelines.yaml").read_text().replace("steps:summary", "steps:boom")
    text += textwrap.dedent('''
      other:
        call: steps:report
        deps: [data/a/take.txt]
        params: [report.mode]
        outs: [other.txt]
    ''').replace("\n", "\n  ").replace("\n  other", "\n  other", 1)
    (ws / "pipelines.yaml").write_text(text)
    proc = a2f(ws, "run", "--keep-going")
    assert proc.returncode == 1
    assert "stage report: not run (upstream summary failed)" in proc.stderr
    assert "other" in runs(ws)
    assert (ws / "other.txt").exists() and not (ws / "report.txt").exists()
