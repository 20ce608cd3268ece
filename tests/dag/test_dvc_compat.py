"""The DVC feature suite against DVC itself: `a2f dag --items` lists DVC's stages and edges, `a2f run` makes what
`dvc repro` makes, and a params or dep change reruns what `dvc status` says changed, making the same files again
(DVC is in the dev extra)."""

from __future__ import annotations

import contextlib
import io
import textwrap
import warnings
from pathlib import Path
from typing import Callable

import pytest

from tests.conftest import a2f
from tests.dag.dvc_features import FEATURES, INPUTS
from tests.dvc_graphs import from_a2f, from_dvc_dot

NOT_OUTPUTS = {"dvc.yaml", "dvc.lock", "pipelines.lock", ".dvcignore"}


@pytest.fixture(scope="module")
def dvc() -> Callable[[list[str]], int]:
    """DVC's own command line, run in this process (its start-up, ~0.6 s a command, paid once)."""
    return pytest.importorskip("dvc.cli", reason="DVC is not installed (it is in the dev extra: pip install -e .[dev])").main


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


def _dvc(main: Callable[[list[str]], int], ws: Path, *args: str) -> str:
    """`dvc ARGS` in `ws` (DVC's cli.main, as DVC's own tests call it); its standard output."""
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ws)
        mp.setenv("DVC_NO_ANALYTICS", "1")
        mp.setenv("DVC_SITE_CACHE_DIR", str(ws / ".dvc-site"))
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # DVC's own deprecation noise, unseen when it runs as a command
            rc = main(list(args))
    assert rc == 0, f"dvc {' '.join(args)}: exit {rc}: {out.getvalue()}{err.getvalue()}"
    return out.getvalue()


def _dvc_graph(main: Callable[[list[str]], int], ws: Path) -> tuple[set[str], set[tuple[str, str]]]:
    return from_dvc_dot(_dvc(main, ws, "dag", "--dot"))


def _a2f_graph(ws: Path) -> tuple[set[str], set[tuple[str, str]]]:
    return from_a2f(a2f(ws, "dag", "--items", check=True).stdout)


def _outputs(ws: Path) -> dict[str, str]:
    skip = (".dvc", ".a2f", "logs", ".dvc-site")
    return {str(p.relative_to(ws)): p.read_text() for p in sorted(ws.rglob("*"))
            if p.is_file() and p.relative_to(ws).parts[0] not in skip and p.name not in NOT_OUTPUTS}


def _dvc_changed(main: Callable[[list[str]], int], ws: Path) -> set[str]:
    out = _dvc(main, ws, "status")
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
