"""The DVC feature suite against DVC itself: `a2f dag --items` lists DVC's stages and edges, `a2f run` makes what
`dvc repro` makes, and a params or dep change reruns what `dvc status` says changed, making the same files again
(DVC is in the dev extra)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests.conftest import a2f
from tests.dag.dvc_features import FEATURES, INPUTS
from tests.dvc_graphs import from_a2f, from_dvc_dot

NOT_OUTPUTS = {"dvc.yaml", "dvc.lock", "pipelines.lock", ".dvcignore"}


@pytest.fixture(scope="module")
def dvc() -> str:
    exe = Path(sys.executable).with_name("dvc")
    if not exe.is_file():
        pytest.skip("DVC is not installed (it is in the dev extra: pip install -e .[dev])")
    return str(exe)


def _workspace(root: Path, name: str) -> Path:
    feature = FEATURES[name]
    root.mkdir(parents=True)
    for rel, text in {**INPUTS, **feature.get("files", {})}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    for rel, text in feature.get("outside", {}).items():  # beside the workspace: DVC's external deps
        (root.parent / rel).parent.mkdir(parents=True, exist_ok=True)
        (root.parent / rel).write_text(text)
    if feature["yaml"] is not None:
        (root / "dvc.yaml").write_text(textwrap.dedent(feature["yaml"]).lstrip())
    (root / ".dvc").mkdir(exist_ok=True)  # a repository's root, as `dvc init` leaves it (a2f only looks for it)
    return root


def _dvc(exe: str, ws: Path, *args: str) -> str:
    env = dict(os.environ, DVC_NO_ANALYTICS="1", DVC_SITE_CACHE_DIR=str(ws / ".dvc-site"))
    proc = subprocess.run([exe, *args], cwd=ws, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, f"dvc {' '.join(args)}: {proc.stdout}{proc.stderr}"
    return proc.stdout


def _dvc_graph(exe: str, ws: Path) -> tuple[set[str], set[tuple[str, str]]]:
    return from_dvc_dot(_dvc(exe, ws, "dag", "--dot"))


def _a2f_graph(ws: Path) -> tuple[set[str], set[tuple[str, str]]]:
    return from_a2f(a2f(ws, "dag", "--items", check=True).stdout)


def _outputs(ws: Path) -> dict[str, str]:
    skip = (".dvc", ".a2f", "logs", ".dvc-site")
    return {str(p.relative_to(ws)): p.read_text() for p in sorted(ws.rglob("*"))
            if p.is_file() and p.relative_to(ws).parts[0] not in skip and p.name not in NOT_OUTPUTS}


def _dvc_changed(exe: str, ws: Path) -> set[str]:
    out = _dvc(exe, ws, "status")
    return {line[:-1] for line in out.splitlines() if line.endswith(":") and not line.startswith(("\t", " "))}


def _a2f_changed(ws: Path) -> set[str]:
    lines = a2f(ws, "status", check=True).stdout.splitlines()
    return {line.split(": ")[0] for line in lines if ": " in line and not line.startswith("note:") and "(maybe)" not in line}


@pytest.mark.parametrize("name", sorted(FEATURES))
def test_feature_matches_dvc(dvc, tmp_path, name):
    ours, theirs = _workspace(tmp_path / "a2f", name), _workspace(tmp_path / "dvc", name)
    _dvc(dvc, theirs, "init", "--no-scm", "-q", "-f")
    assert _a2f_graph(ours) == _dvc_graph(dvc, theirs)
    _dvc(dvc, theirs, "repro", "-q", "--all-pipelines")
    a2f(ours, "run", check=True)
    assert _outputs(ours) == _outputs(theirs)
    assert not list(ours.rglob("dvc.lock")) and not list((ours / ".dvc").iterdir())
    change = FEATURES[name].get("change")
    if change:
        for ws in (ours, theirs):
            (ws / change[0]).write_text(change[1])
        always = {s for s in _a2f_changed(ours) if s in ("stamp",)}
        assert _a2f_changed(ours) - always == set(FEATURES[name]["rerun"]) == _dvc_changed(dvc, theirs) - always
        _dvc(dvc, theirs, "repro", "-q", "--all-pipelines")
        a2f(ours, "run", check=True)
        assert _outputs(ours) == _outputs(theirs)  # the rerun makes what DVC's makes
