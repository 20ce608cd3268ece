"""A cmd stage's arguments are split first and substituted one by one: item values never re-split or run as shell."""

from __future__ import annotations

import ast
import json
import sys

from tests.conftest import a2f

WRITE = "import sys, pathlib; pathlib.Path(sys.argv[2]).write_text(repr(sys.argv[1:]))"


def test_items_with_spaces_and_shell_characters_stay_one_argument(tmp_path):
    items = ["a b", "x;rm -rf y", "-n", "q'uote"]
    (tmp_path / "pipelines.yaml").write_text(
        "stages:\n  echo:\n"
        f"    cmd: {json.dumps(f'{sys.executable} -c {json.dumps(WRITE)} ${{item}} out/${{item}}.txt')}\n"
        f"    foreach: {json.dumps(items)}\n"
        '    outs: ["out/${item}.txt"]\n')
    (tmp_path / "out").mkdir()
    proc = a2f(tmp_path, "run")
    assert proc.returncode == 0, proc.stderr
    for item in items:
        assert ast.literal_eval((tmp_path / "out" / f"{item}.txt").read_text()) == [item, f"out/{item}.txt"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(f"{i}.txt" for i in items)
