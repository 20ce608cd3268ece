"""One runner per workspace: a second one exits at once naming the holder; a dead holder's lock is taken over."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time

from tests.conftest import REPO, a2f
from tests.dag.test_atomic import SLOW, _wait_for


def test_second_runner_exits_at_once_naming_the_holder(ws):
    (ws / "pipelines.yaml").write_text(textwrap.dedent(SLOW))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    first = subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", str(ws), "run"], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(ws / "slow.started")
        t0 = time.monotonic()
        second = a2f(ws, "run")
        assert time.monotonic() - t0 < 10
        assert second.returncode == 3
        assert f"another a2f run holds it (pid {first.pid}" in second.stderr
    finally:
        first.wait(timeout=60)
    assert first.returncode == 0


def test_stale_lock_of_dead_process_is_taken_over(ws):
    lock = ws / ".a2f" / "run.lock"
    lock.parent.mkdir(parents=True)
    lock.write_text(json.dumps({"pid": 999999, "host": "x", "since": "then", "command": "a2f run", "active": True}))
    proc = a2f(ws, "run")
    assert proc.returncode == 0, proc.stderr
    assert "took over the workspace lock of pid 999999" in proc.stderr
