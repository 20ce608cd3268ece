"""Console output: colour and redraws on a terminal only; NO_COLOR and non-terminals get plain lines."""

from __future__ import annotations

import os
import pty
import subprocess
import sys

from tests.conftest import REPO


def _run_in_pty(ws, env_extra: dict) -> str:
    """`a2f run` with its stderr on a real pseudo-terminal; what the terminal received."""
    master, slave = pty.openpty()
    env = dict(os.environ, PYTHONPATH=str(REPO), TERM="xterm", **env_extra)
    if "NO_COLOR" not in env_extra:
        env.pop("NO_COLOR", None)
    proc = subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", str(ws), "run", "-f"], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=slave, env=env)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(master)
    assert proc.returncode == 0
    return b"".join(chunks).decode()


def test_a_terminal_gets_colour(ws):
    assert "\x1b[32mdone\x1b[0m" in _run_in_pty(ws, {})


def test_no_color_turns_colour_off_on_a_terminal(ws):
    out = _run_in_pty(ws, {"NO_COLOR": "1"})
    assert "done" in out and "\x1b[" not in out


def test_a_pipe_gets_one_line_per_item_and_no_redraws(ws):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), "run", "-f"], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0 and "\r" not in proc.stderr and "\x1b[" not in proc.stderr
    items = [line for line in proc.stderr.splitlines() if line.strip().startswith("[") and " done in " in line]
    assert len(items) == 4  # copy@a, copy@b, summary, report: one line each
