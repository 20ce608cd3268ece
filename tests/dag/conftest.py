"""A toy workspace for runner tests: real files, real stage functions, real subprocesses."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

STEPS = '''
import os, shutil, time, json
from pathlib import Path

def _log_run(ctx):
    with open(ctx.root / "runs.txt", "a") as fh:
        fh.write((ctx.stage if ctx.item is None else f"{ctx.stage}@{ctx.item}") + "\\n")

def copy(params, ctx):
    _log_run(ctx)
    shutil.copytree(ctx.deps[0], ctx.outs[0], dirs_exist_ok=True)
    (ctx.outs[0] / "factor.txt").write_text(str(params["scale"]["factor"]))

def summary(params, ctx):
    _log_run(ctx)
    files = sorted(p for p in ctx.deps[0].rglob("*") if p.is_file())
    lines = [f"{p.relative_to(ctx.deps[0]).as_posix()}: {p.read_text()}" for p in files]
    ctx.outs[0].write_text("\\n".join(lines) + "\\n")

def report(params, ctx):
    _log_run(ctx)
    ctx.outs[0].write_text(f"mode={params['report']['mode']}\\n" + ctx.deps[0].read_text())

def slow(params, ctx):
    _log_run(ctx)
    out = ctx.outs[0]
    for i in range(int(params["slow"]["steps"])):
        (out / f"part-{i:03d}.txt").write_text(str(i) * 1000)
        if i == 2:
            (ctx.root / "slow.started").write_text(str(os.getpid()))
        ctx.progress(i + 1, params["slow"]["steps"], "parts")
        time.sleep(params["slow"]["sleep"])

def rendezvous(params, ctx):
    _log_run(ctx)
    me, other = ctx.root / f"{ctx.stage}.started", ctx.root / ("b.started" if ctx.stage == "a" else "a.started")
    me.write_text("x")
    deadline = time.monotonic() + 20
    while not other.exists():
        if time.monotonic() > deadline:
            raise RuntimeError("the other stage never started: not run in parallel")
        time.sleep(0.02)
    ctx.outs[0].write_text(ctx.stage)

def boom(params, ctx):
    _log_run(ctx)
    (ctx.outs[0]).write_text("half")
    raise ValueError("data/broken.csv line 3 column x: not a number")
'''

PIPELINE = '''
stages:
  copy:
    call: steps:copy
    foreach: {glob: "data/*/"}
    deps: ["data/${item}/"]
    params: [scale.factor]
    outs: ["copied/${item}/"]
  summary:
    call: steps:summary
    deps: [copied/]
    outs: [summary.txt]
  report:
    call: steps:report
    deps: [summary.txt]
    params: [report.mode]
    outs: [report.txt]
'''

PARAMS = '''
scale: {factor: 2}
report: {mode: short}
slow: {steps: 40, sleep: 0.05}
'''


@pytest.fixture
def ws(tmp_path: Path) -> Path:
    """A workspace with two takes under data/ and the copy -> summary -> report pipeline."""
    root = tmp_path / "ws"
    for take, text in (("a", "alpha"), ("b", "beta")):
        (root / "data" / take).mkdir(parents=True)
        (root / "data" / take / "take.txt").write_text(text)
    (root / "steps.py").write_text(textwrap.dedent(STEPS))
    (root / "pipelines.yaml").write_text(textwrap.dedent(PIPELINE))
    (root / "params.yaml").write_text(textwrap.dedent(PARAMS))
    return root


def runs(root: Path) -> list[str]:
    """Items that ran since the last call (read and reset runs.txt)."""
    path = root / "runs.txt"
    if not path.exists():
        return []
    lines = path.read_text().split()
    path.unlink()
    return sorted(lines)
