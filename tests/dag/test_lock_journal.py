"""Each finished item is journaled at once (one fsynced line), and the YAML lock is rewritten per stage: a crash
after an item keeps that item done, and every reader of the lock sees it."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import yaml

from tests.conftest import REPO, a2f
from tests.dag.conftest import runs


def _kill_at(ws, point: str) -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO), A2F_KILL_AT=point)
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), "run", "-j", "1"], env=env,
                          capture_output=True, text=True, timeout=120, start_new_session=True)
    assert proc.returncode == -9


def test_an_item_journaled_before_a_crash_stays_done(ws):
    _kill_at(ws, "locked:1")  # SIGKILL just after the first item's journal line
    assert runs(ws) == ["copy@a"]
    lines = (ws / ".a2f" / "lock.journal").read_text().splitlines()
    assert [json.loads(line)["key"] for line in lines] == ["a"]
    assert "copy@a" not in a2f(ws, "status", check=True).stdout  # status applies the journal
    a2f(ws, "run", check=True)
    assert runs(ws) == ["copy@b", "report", "summary"]  # the journaled item is not run again
    assert not (ws / ".a2f" / "lock.journal").exists()  # folded into the YAML
    assert set(yaml.safe_load((ws / "pipelines.lock").read_text())["stages"]["copy"]["items"]) == {"a", "b"}


def test_a_torn_last_journal_line_is_skipped(ws):
    _kill_at(ws, "locked:2")
    assert runs(ws) == ["copy@a", "copy@b"]
    journal = ws / ".a2f" / "lock.journal"
    text = journal.read_text()
    journal.write_text(text[: len(text) - 40])  # a crash mid-append leaves half a line
    status = a2f(ws, "status", check=True).stdout
    assert "copy@a" not in status and "copy@b: never run" in status
    a2f(ws, "run", check=True)
    assert runs(ws) == ["copy@b", "report", "summary"]  # only the item whose line was torn runs again


def test_a_journal_older_than_the_yaml_is_ignored(ws):
    _kill_at(ws, "locked:1")
    stale = (ws / ".a2f" / "lock.journal").read_text()
    a2f(ws, "run", check=True)
    runs(ws)
    (ws / ".a2f" / "lock.journal").write_text(stale.replace('"factor":2', '"factor":9'))
    assert "copy@a" not in a2f(ws, "status", check=True).stdout  # the stale line (another factor) is not applied
    a2f(ws, "run", check=True)
    assert runs(ws) == []
