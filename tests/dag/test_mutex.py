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


def test_lock_and_hash_cache_are_read_under_the_mutex(ws, monkeypatch):
    """A run that starts as another ends must not work from the lock it read before taking the workspace."""
    import fcntl

    from dag import runner
    from dag.progress import Console

    seen = []
    real_lockfile, real_cache = runner.Lockfile, runner.HashCache

    def held() -> bool:
        fd = os.open(ws / ".a2f" / "run.lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another open file: fails while the run holds it
            fcntl.flock(fd, fcntl.LOCK_UN)
            return False
        except BlockingIOError:
            return True
        finally:
            os.close(fd)

    def lockfile(root):
        seen.append(("lock", held()))
        return real_lockfile(root)

    def cache(root):
        seen.append(("cache", held()))
        return real_cache(root)

    (ws / ".a2f").mkdir(exist_ok=True)
    monkeypatch.setattr(runner, "Lockfile", lockfile)
    monkeypatch.setattr(runner, "HashCache", cache)
    monkeypatch.chdir(ws)
    assert runner.run(ws, runner.Options(), Console()) == 0
    assert seen and all(h for _, h in seen), seen
