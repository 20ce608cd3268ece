"""Shared test helpers: run the real `a2f` CLI in a subprocess against temp workspaces."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def a2f(ws: Path, *args: str, check: bool = False, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run `a2f -C ws ARGS` as a real process; returns the completed process (text mode)."""
    full_env = dict(os.environ, PYTHONPATH=str(REPO), **(env or {}))
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), *args], capture_output=True, text=True,
                          timeout=timeout, env=full_env)
    if check and proc.returncode != 0:
        raise AssertionError(f"a2f {' '.join(args)} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture(scope="session")
def shared() -> Path:
    """The read-only shared/ folder beside the checkout; skips naming the path when absent."""
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} is absent")
    return SHARED


@pytest.fixture(scope="session")
def daily(tmp_path_factory) -> Path:
    """A small real workspace run to the end: good and bad simulated takes (see tests/daily.py); do not change it."""
    from tests.daily import build

    return build(tmp_path_factory.mktemp("daily") / "ws")


@pytest.fixture(scope="session")
def campaign_template(tmp_path_factory) -> Path:
    """The fault campaign's workspace (tests/campaign.py), built and never run: copy it, never change it."""
    from tests import campaign as C

    base = tmp_path_factory.mktemp("campaign")
    return C.build(base / "template", C.make_external(base / "external"))


@pytest.fixture(scope="session")
def campaign_clean(campaign_template, tmp_path_factory) -> dict[str, str]:
    """The outputs (path -> sha256) of one clean local `a2f run -j 2` of a copy of campaign_template."""
    from tests import campaign as C

    ws = C.copy_workspace(campaign_template, tmp_path_factory.mktemp("clean") / "ws")
    proc = C.run(ws, jobs=2)
    assert proc.returncode == 0, proc.stderr
    return C.outputs(ws)
