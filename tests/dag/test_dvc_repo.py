"""A DVC repository of several dvc.yaml files read as one pipeline: addresses, targets, errors and notes name the
file, and paths are bounded by the repository root (the workspace), not by each dvc.yaml's folder."""

from __future__ import annotations

import textwrap

import pytest

from tests.conftest import a2f

ROOT = """
stages:
  base:
    cmd: cat data/a.txt > base.txt
    deps: [data/a.txt]
    outs: [base.txt]
"""
SUB = """
stages:
  use:
    cmd: cat ../base.txt > used.txt
    deps: [../base.txt]
    outs:
      - used.txt:
          cache: false
artifacts:
  used: {path: used.txt}
"""
OTHER = """
stages:
  apart:
    wdir: ..
    cmd: echo apart > apart.txt
    outs:
      - apart.txt:
          cache: false
artifacts:
  apart: {path: apart.txt}
"""


@pytest.fixture
def repo(tmp_path):
    ws = tmp_path / "repo"
    for rel, text in {"dvc.yaml": ROOT, "sub/dvc.yaml": SUB, "other/dvc.yaml": OTHER, "data/a.txt": "alpha\n"}.items():
        (ws / rel).parent.mkdir(parents=True, exist_ok=True)
        (ws / rel).write_text(textwrap.dedent(text).lstrip())
    (ws / ".dvc").mkdir()
    return ws


def test_stages_of_every_file_are_listed_by_their_dvc_address(repo):
    items = a2f(repo, "dag", "--items", check=True).stdout
    assert "sub/dvc.yaml:use  <- base" in items and "other/dvc.yaml:apart  <- -" in items


def test_running_one_file_runs_its_stages_and_what_they_need(repo):
    a2f(repo, "run", "sub/dvc.yaml", check=True)
    assert (repo / "sub" / "used.txt").read_text() == "alpha\n"
    assert not (repo / "apart.txt").exists()
    a2f(repo, "run", "other/dvc.yaml:apart", check=True)
    assert (repo / "apart.txt").read_text() == "apart\n"


def test_notes_are_said_once_naming_the_first_file(repo):
    status = a2f(repo, "status", check=True).stdout
    assert status.count("top-level 'artifacts' kept and ignored") == 1
    assert "note: other/dvc.yaml: top-level 'artifacts' kept and ignored" in status
    assert status.count("outs option 'cache' kept and ignored") == 1


def test_an_out_of_the_repository_names_the_file_and_stage(repo):
    (repo / "sub" / "dvc.yaml").write_text(SUB.replace("- used.txt:", "- ../../used.txt:"))
    proc = a2f(repo, "status")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "sub/dvc.yaml: stage 'use': key 'outs': '../../used.txt' is outside the workspace" in proc.stderr


def test_a_whole_workspace_out_names_the_dvc_yaml_not_pipelines_yaml(repo):
    (repo / "sub" / "dvc.yaml").write_text(SUB.replace("- used.txt:", "- ..:"))
    proc = a2f(repo, "status")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "a2f: error: sub/dvc.yaml: stage 'use': key 'outs': path '.' is the whole workspace" in proc.stderr


def test_a_missing_dep_names_the_dvc_yaml_not_pipelines_yaml(repo):
    (repo / "sub" / "dvc.yaml").write_text(SUB.replace("[../base.txt]", "[../base.txt, ../nowhere.txt]"))
    proc = a2f(repo, "run")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "a2f: error: sub/dvc.yaml: stage 'use': key 'deps': 'nowhere.txt' does not exist" in proc.stderr


def test_a_sub_folder_taken_for_the_workspace_says_where_to_run(repo):
    proc = a2f(repo / "sub", "status")
    assert proc.returncode == 2 and "run a2f in the repository's root folder" in proc.stderr


def test_a_file_with_no_stages_as_target_is_refused(repo):
    proc = a2f(repo, "run", "nowhere/dvc.yaml")
    assert proc.returncode == 2 and "nowhere/dvc.yaml: no stages of a dvc.yaml there" in proc.stderr
