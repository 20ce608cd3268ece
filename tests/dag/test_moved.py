"""A stage whose module its package has moved: old pipelines.yaml files run at the new path, with a one-line note."""

from __future__ import annotations

import textwrap
from pathlib import Path

from tests.conftest import a2f

PIPELINE = """
stages:
  make:
    call: toolpkg.old_place:make
    outs: [out.txt]
"""


def _workspace(ws: Path, moved: str) -> Path:
    pkg = ws / "toolpkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(moved)
    (pkg / "grouped").mkdir()
    (pkg / "grouped" / "__init__.py").write_text("")
    (pkg / "grouped" / "new_place.py").write_text(textwrap.dedent("""
        def make(params, ctx):
            ctx.outs[0].write_text("made\\n")
    """))
    (ws / "pipelines.yaml").write_text(PIPELINE)
    return ws


def test_an_old_call_path_runs_at_the_path_its_package_records(tmp_path):
    ws = _workspace(tmp_path / "ws", 'MOVED = {"toolpkg.old_place": "toolpkg.grouped.new_place"}\n')
    proc = a2f(ws, "run")
    assert proc.returncode == 0, proc.stderr
    assert (ws / "out.txt").read_text() == "made\n"
    notes = [line for line in proc.stderr.splitlines() if "has moved" in line]
    assert notes == ["note: pipelines.yaml: stage 'make': call 'toolpkg.old_place:make' has moved to "
                     "'toolpkg.grouped.new_place:make'; running that (update the file to silence this note)"]
    assert "toolpkg.grouped.new_place:make" in (ws / "pipelines.lock").read_text()


def test_a_call_moved_function_by_function_follows_moved_calls(tmp_path):
    ws = _workspace(tmp_path / "ws", 'MOVED_CALLS = {"toolpkg.old_place:make": "toolpkg.grouped.new_place:make"}\n')
    proc = a2f(ws, "run")
    assert proc.returncode == 0, proc.stderr
    assert (ws / "out.txt").read_text() == "made\n"


def test_a_missing_module_that_no_package_moved_is_one_line_naming_the_stage(tmp_path):
    ws = _workspace(tmp_path / "ws", "")
    proc = a2f(ws, "run")
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert "make" in proc.stderr and "module 'toolpkg.old_place' not found" in proc.stderr
    assert not (ws / "out.txt").exists()
