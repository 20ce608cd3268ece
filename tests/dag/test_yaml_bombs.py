"""YAML alias bombs and other unbounded YAML: every file a2f reads ends in one line, in bounded memory and time."""

from __future__ import annotations

import os
import resource
import subprocess
import sys

from tests.conftest import REPO
from tests.dag.conftest import PARAMS

MEMORY = 1 << 30  # address space allowed to the a2f process: a bomb expanded would need several times this


def bomb(key: str, indent: str = "", levels: int = 9, fan: int = 9) -> str:
    """A few hundred bytes of YAML under `key` whose aliases stand for fan**levels strings."""
    names = [f"l{i}" for i in range(levels + 1)]
    lines = [f"{key}:", f"  {names[0]}: &{names[0]} [{', '.join(['lol'] * fan)}]"]
    for prev, name in zip(names, names[1:]):
        lines.append(f"  {name}: &{name} [{', '.join([f'*{prev}'] * fan)}]")
    return "".join(f"{indent}{line}\n" for line in lines)


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def a2f_bounded(ws, *args: str) -> subprocess.CompletedProcess:
    """`a2f -C ws ARGS` under a 1 GiB address-space limit and a 60 s timeout."""
    return subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), *args], capture_output=True, text=True,
                          timeout=60, preexec_fn=_limit, cwd=REPO, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})


def one_line_error(proc: subprocess.CompletedProcess, name: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"a2f: error: {name}") and "expands to more than" in proc.stderr, proc.stderr


def test_a_dvc_yaml_bomb_in_meta_is_one_line(tmp_path):
    (tmp_path / "dvc.yaml").write_text("stages:\n  s:\n    cmd: echo hi\n" + bomb("meta", "    "))
    one_line_error(a2f_bounded(tmp_path, "status"), "dvc.yaml")


def test_a_params_yaml_bomb_is_one_line(ws):
    (ws / "params.yaml").write_text(PARAMS + bomb("extra"))
    one_line_error(a2f_bounded(ws, "status"), "params.yaml")


def test_a_lock_file_bomb_is_one_line(ws):
    (ws / "pipelines.lock").write_text("schema: 1\nstages: {}\n" + bomb("extra"))
    one_line_error(a2f_bounded(ws, "status"), "pipelines.lock")


def test_a_recursive_alias_is_one_line(ws):
    (ws / "params.yaml").write_text(PARAMS + "loop: &loop [*loop]\n")
    proc = a2f_bounded(ws, "status")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith("a2f: error: params.yaml") and "recursive" in proc.stderr, proc.stderr


def test_anchors_and_merge_keys_of_moderate_size_still_load(ws):
    (ws / "params.yaml").write_text(PARAMS + "base: &base {lr: 0.1, depth: 2}\nrun: {<<: *base, depth: 3}\n")
    proc = a2f_bounded(ws, "params")
    assert proc.returncode == 0 and "run:\n  lr: 0.1\n  depth: 3" in proc.stdout, proc.stdout + proc.stderr


def test_vars_doubling_through_interpolation_is_one_line(tmp_path):
    steps = "".join(f"  - v{i + 1}: ${{v{i}}}${{v{i}}}\n" for i in range(40))
    (tmp_path / ".dvc").mkdir()
    (tmp_path / "dvc.yaml").write_text(f"vars:\n  - v0: abcdefghijklmnop\n{steps}stages:\n  s:\n    cmd: echo ${{v40}}\n")
    proc = a2f_bounded(tmp_path, "status")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith("a2f: error: dvc.yaml: key 'vars': ") and "interpolates to more than" in proc.stderr


def test_a_fifo_or_device_as_a_spec_file_is_one_line(tmp_path):
    (tmp_path / ".dvc").mkdir()
    os.mkfifo(tmp_path / "dvc.yaml")
    proc = a2f_bounded(tmp_path, "status")
    assert proc.returncode == 2 and proc.stderr == "a2f: error: dvc.yaml: not a regular file (a FIFO, a device or a socket): not read\n"
    (tmp_path / "dvc.yaml").unlink()
    (tmp_path / "dvc.yaml").symlink_to("/dev/zero")
    proc = a2f_bounded(tmp_path, "status")
    assert proc.returncode == 2 and proc.stderr.startswith("a2f: error: dvc.yaml: not a regular file"), proc.stderr


def test_a_dvc_json_vars_file_is_bounded_in_size_and_depth(tmp_path):
    """JSON vars files of a dvc.yaml: larger than the record bound, or nested past the parser's depth, end in one line."""
    (tmp_path / "dvc.yaml").write_text("vars:\n  - big.json\nstages:\n  s:\n    cmd: echo hi\n")
    with open(tmp_path / "big.json", "wb") as fh:  # sparse: 65 MiB of nothing, refused from its size
        fh.truncate(65 << 20)
    proc = a2f_bounded(tmp_path, "status")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "big.json" in proc.stderr and "larger than 64 MiB" in proc.stderr, proc.stderr
    (tmp_path / "big.json").write_text("[" * 200_000 + "]" * 200_000)
    proc = a2f_bounded(tmp_path, "status")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "big.json" in proc.stderr, proc.stderr
