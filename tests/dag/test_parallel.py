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


DIES = '''
import os, signal, time

def die_or_finish(params, ctx):
    me = ctx.root / f"{ctx.stage}.started"
    me.write_text("x")
    other = ctx.root / ("b.started" if ctx.stage == "a" else "a.started")
    deadline = time.monotonic() + 20
    while not other.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    if ctx.stage == "a":
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would
    time.sleep(0.5)  # still running when its neighbour's worker dies
    ctx.outs[0].write_text(ctx.stage)
'''


def test_a_dead_worker_fails_only_its_own_item(ws):
    (ws / "dies.py").write_text(DIES)
    (ws / "pipelines.yaml").write_text(textwrap.dedent(PAIR).replace("steps:rendezvous", "dies:die_or_finish"))
    proc = a2f(ws, "run", "-j", "2", "--keep-going", timeout=60)
    assert proc.returncode == 1
    assert "worker process died (killed by signal 9" in proc.stderr
    assert (ws / "b.txt").read_text() == "b" and not (ws / "a.txt").exists()
    lock = (ws / "pipelines.lock").read_text()
    assert "b.txt" in lock and "a.txt" not in lock
