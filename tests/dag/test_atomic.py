"""Failures, kills and interrupts leave previous outputs and the lock as they were."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import yaml

from tests.conftest import REPO, a2f
from tests.dag.conftest import runs

SLOW = '''
stages:
  slow:
    call: steps:slow
    deps: [data/]
    params: [slow]
    outs: [slowout/]
  after:
    call: steps:summary
    deps: [slowout/]
    outs: [after.txt]
'''


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _stable_lock(root: Path) -> dict:
    lock = yaml.safe_load((root / "pipelines.lock").read_text())
    for body in lock["stages"].values():
        for entry in body.get("items", {"": body}).values():
            entry.pop("finished", None)
            entry.pop("duration_s", None)
    return lock


def _start_run(ws: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", str(ws), "run"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(path: Path, timeout: float = 30) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.02)


def test_sigkill_mid_stage_then_rerun_equals_clean_run(ws, tmp_path):
    (ws / "pipelines.yaml").write_text(textwrap.dedent(SLOW))
    a2f(ws, "run", check=True)  # a first good state
    runs(ws)
    (ws / "slow.started").unlink()
    (ws / "params.yaml").write_text((ws / "params.yaml").read_text().replace("steps: 40", "steps: 30"))
    before = _tree(ws / "slowout")
    proc = _start_run(ws)
    _wait_for(ws / "slow.started")
    os.killpg(proc.pid, signal.SIGKILL)  # the runner and its worker, as a crash or OOM kill would
    proc.wait()
    (ws / "slow.started").unlink()
    assert _tree(ws / "slowout") == before, "a killed stage must not touch its previous outputs"
    a2f(ws, "run", check=True)
    assert runs(ws) == ["after", "slow", "slow"]
    clean = tmp_path / "clean"
    import shutil

    shutil.copytree(ws, clean, ignore=shutil.ignore_patterns("slowout", "after.txt", "pipelines.lock", ".a2f", "logs"))
    a2f(clean, "run", check=True)
    assert _tree(ws / "slowout") == _tree(clean / "slowout")
    assert _stable_lock(ws) == _stable_lock(clean)
    assert not [p for p in ws.rglob("*a2f-tmp*")], "temporary outputs left behind"


def test_failed_stage_keeps_previous_outputs_and_lock(ws):
    a2f(ws, "run", check=True)
    lock_before = (ws / "pipelines.lock").read_text()
    report_before = (ws / "report.txt").read_text()
    (ws / "pipelines.yaml").write_text((ws / "pipelines.yaml").read_text().replace("steps:report", "steps:boom"))
    proc = a2f(ws, "run")
    assert proc.returncode == 1
    assert "report: data/broken.csv line 3 column x: not a number" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert (ws / "report.txt").read_text() == report_before
    assert (ws / "pipelines.lock").read_text() == lock_before
    assert "Traceback" in (ws / "logs" / "report.log").read_text()
    assert "report: stage definition changed" in a2f(ws, "status").stdout


def test_failed_cmd_stage_restores_set_aside_outputs(ws):
    (ws / "tool.py").write_text(textwrap.dedent('''
        import sys
        from pathlib import Path
        Path(sys.argv[1]).write_text("new")
        sys.exit(int(sys.argv[2]))
    '''))
    (ws / "pipelines.yaml").write_text(textwrap.dedent(f'''
        stages:
          tool:
            cmd: {sys.executable} tool.py out.txt ${{report.code}}
            deps: [tool.py]
            params: [report.code]
            outs: [out.txt]
    '''))
    (ws / "params.yaml").write_text("report: {code: 0}\n")
    a2f(ws, "run", check=True)
    (ws / "out.txt").write_text("previous good output")
    lock = (ws / "pipelines.lock").read_text()
    proc = a2f(ws, "run", "--set", "report.code=3")
    assert proc.returncode == 1 and "tool: command failed (exit code 3)" in proc.stderr
    assert (ws / "out.txt").read_text() == "previous good output"
    assert (ws / "pipelines.lock").read_text() == lock


def test_ctrl_c_stops_cleanly_with_one_line(ws):
    (ws / "pipelines.yaml").write_text(textwrap.dedent(SLOW))
    proc = _start_run(ws)
    _wait_for(ws / "slow.started")
    os.kill(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert "interrupted" in err and "Traceback" not in err
    assert not (ws / "slowout").exists() and not list(ws.glob(".slowout*"))
    assert not (ws / "pipelines.lock").exists()


def test_stage_that_writes_no_output_fails(ws):
    (ws / "steps.py").write_text((ws / "steps.py").read_text() + "\ndef lazy(params, ctx):\n    pass\n")
    (ws / "pipelines.yaml").write_text("stages:\n  lazy:\n    call: steps:lazy\n    outs: [nothing.txt]\n")
    proc = a2f(ws, "run")
    assert proc.returncode == 1 and "lazy: stage did not write out nothing.txt" in proc.stderr


def test_recovery_sweeps_temporary_outs_of_items_never_locked(ws):
    """A kill inside a new item leaves `copied/.zz.a2f-tmp`; downstream globs must never see it as a take."""
    a2f(ws, "run", check=True)
    ghost = ws / "copied" / ".zz.a2f-tmp"
    ghost.mkdir()
    (ghost / "take.txt").write_text("half")
    proc = a2f(ws, "run")
    assert proc.returncode == 0, proc.stderr
    assert "recovered copied/zz/: removed unfinished output" in proc.stderr + proc.stdout
    assert not ghost.exists() and sorted(p.name for p in (ws / "copied").iterdir()) == ["a", "b"]
