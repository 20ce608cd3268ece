"""Command-line habits: every command's --help explains each flag and ends with an example; completion works."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import pytest

from dag.cli import EXAMPLES, build_parser
from tests.conftest import REPO, a2f


def _commands() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_every_flag_of_every_command_says_what_it_does():
    missing = [f"{name} {a.dest}" for name, p in _commands().items() for a in p._actions
               if not isinstance(a, argparse._HelpAction) and not a.help]
    assert missing == []
    assert set(EXAMPLES) == set(_commands())


@pytest.mark.parametrize("command", sorted(EXAMPLES))
def test_help_ends_with_an_example(tmp_path, command):
    proc = a2f(tmp_path, command, "--help")
    assert proc.returncode == 0 and proc.stdout.rstrip().endswith(EXAMPLES[command].splitlines()[-1].strip())
    assert "\nexample:\n" in proc.stdout


def test_top_level_help_lists_exit_codes_and_version(tmp_path):
    assert "exit codes: 0 done; 1 a stage failed; 2 bad input" in a2f(tmp_path, "--help").stdout
    assert a2f(tmp_path, "--version").stdout.startswith("a2f ")


def test_shell_completion_completes_commands(tmp_path):
    pytest.importorskip("argcomplete", reason="argcomplete is in the dev extra")
    out = tmp_path / "completions"
    env = dict(os.environ, PYTHONPATH=str(REPO), COMP_LINE="a2f ta", COMP_POINT="6", _ARGCOMPLETE="1",
               _ARGCOMPLETE_STDOUT_FILENAME=str(out))
    subprocess.run([sys.executable, "-m", "dag.cli"], env=env, check=True, timeout=60)
    assert out.read_text().split() == ["takes"]
