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


def _records_ws(tmp_path):
    from tests.rig_takes import write_take

    ws = tmp_path / "rec"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    return ws, write_take(tmp_path / "src", 0, seconds=2)


def test_record_command_waits_then_refuses_naming_the_holder(tmp_path):
    from dag.mutex import RecordsLock

    ws, (values, names, audio) = _records_ws(tmp_path)
    with RecordsLock(ws, "a2f test-holder"):
        t0 = time.monotonic()
        proc = a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
                   "--subset", "T1", "--take", "a", "--fps", "30", "--rig", "toy6", env={"A2F_RECORDS_WAIT_S": "1"})
        assert time.monotonic() - t0 < 30
    assert proc.returncode == 3 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert f"held by pid {os.getpid()} (a2f test-holder" in proc.stderr
    assert not (ws / "raw" / "T1" / "a").exists() and not (ws / "catalog.yaml").exists()


def test_run_reads_its_records_under_the_records_lock(tmp_path):
    from dag.mutex import RecordsLock

    ws, _ = _records_ws(tmp_path)
    with RecordsLock(ws, "a2f test-holder"):
        proc = a2f(ws, "run", "import", env={"A2F_RECORDS_WAIT_S": "1"})
    assert proc.returncode == 3 and "(a2f test-holder" in proc.stderr, proc.stderr
    assert a2f(ws, "run", "import").returncode == 0  # free again: the run's own lock released too


def test_records_lock_of_a_killed_holder_is_free(tmp_path):
    from dag.mutex import RecordsLock

    code = "import sys, time; from pathlib import Path; from dag.mutex import RecordsLock\n" \
           "with RecordsLock(Path(sys.argv[1]), 'holder'):\n    print('held', flush=True); time.sleep(60)\n"
    holder = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert holder.stdout.readline().strip() == "held"
    holder.kill()
    holder.wait()
    with RecordsLock(tmp_path, "after", wait_s=0):
        pass


def test_push_is_refused_while_a_run_holds_the_workspace(tmp_path):
    from dag.mutex import WorkspaceMutex

    ws, _ = _records_ws(tmp_path)
    mutex = WorkspaceMutex(ws)
    mutex.acquire("a2f run (test)")
    try:
        proc = a2f(ws, "push")
    finally:
        mutex.release()
    assert proc.returncode == 3 and f"pid {os.getpid()}" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
