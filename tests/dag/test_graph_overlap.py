"""Templated outs are matched as patterns: `out/per-${item}.txt` beside `out/gen.txt` is a layout, not a clash."""

from __future__ import annotations

from tests.conftest import a2f

SPEC = """
stages:
  per:
    cmd: "true ${{item}}"
    foreach: [a, b]
    outs: ["{per}"]
  gen:
    cmd: "true"
    outs: ["out/gen.txt"]
"""


def test_prefixed_template_beside_a_fixed_out_is_accepted(tmp_path):
    (tmp_path / "pipelines.yaml").write_text(SPEC.format(per="out/per-${item}.txt"))
    proc = a2f(tmp_path, "dag")
    assert proc.returncode == 0, proc.stderr
    assert "per [foreach 2]" in proc.stdout and "gen" in proc.stdout


def test_template_that_can_name_the_fixed_out_is_refused(tmp_path):
    (tmp_path / "pipelines.yaml").write_text(SPEC.format(per="out/${item}.txt"))
    proc = a2f(tmp_path, "dag")
    assert proc.returncode == 2 and "'out/gen.txt' overlaps 'out/${item}.txt'" in proc.stderr
