"""a2f against DVC on a folder of real dvc.yaml files: does a2f accept what DVC accepts, with the same graph?

Usage: python bench/dvc_compat.py DIR   (DIR holds one sub-folder per case, each laid out as the repository it
came from: its dvc.yaml files where they were, with the params and vars files they read). For each case, in a
scratch copy of it: `dvc dag --dot` at its root (after `dvc init --no-scm`; DVC collects every dvc.yaml of the
repository) and `a2f dag --items` at the root of another copy (also `dvc init`ed); prints one line per case (both accept and the instances and edges agree,
or what differs) and the totals. Neither needs the pipeline's deps to exist.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.dvc_graphs import from_a2f, from_dvc_dot  # noqa: E402


def _dvc(ws: Path, *args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("dvc") or str(Path(sys.executable).with_name("dvc"))
    env = dict(os.environ, DVC_NO_ANALYTICS="1", DVC_SITE_CACHE_DIR=str(ws / ".dvc-site"))
    return subprocess.run([exe, *args], cwd=ws, capture_output=True, text=True, env=env, timeout=120)


def dvc_graph(ws: Path) -> tuple[set, set] | str:
    _dvc(ws, "init", "--no-scm", "-q")
    proc = _dvc(ws, "dag", "--dot")
    if proc.returncode != 0:
        return (proc.stderr.strip().splitlines() or ["?"])[0][:160]
    return from_dvc_dot(proc.stdout)


def a2f_graph(ws: Path) -> tuple[set, set] | str:
    _dvc(ws, "init", "--no-scm", "-q")  # a repository as its team has it (a2f only sees that .dvc/ is there)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), "dag", "--items"], capture_output=True,
                          text=True, env=env, timeout=120)
    if proc.returncode != 0:
        return (proc.stderr.strip().splitlines() or ["?"])[-1][:160]
    return from_a2f(proc.stdout)


def main() -> None:
    root = Path(sys.argv[1])
    tally = {"agree": 0, "both refuse": 0, "differ": 0}
    for case in sorted(p for p in root.iterdir() if p.is_dir() and any(p.rglob("dvc.yaml"))):
        with tempfile.TemporaryDirectory() as tmp:
            a, b = Path(tmp) / "a", Path(tmp) / "b"
            shutil.copytree(case, a)
            shutil.copytree(case, b)
            ours, theirs = a2f_graph(a), dvc_graph(b)
        if isinstance(ours, str) and isinstance(theirs, str):
            verdict, why = "both refuse", f"a2f: {ours} | dvc: {theirs}"
        elif ours == theirs:
            verdict, why = "agree", f"{len(ours[0])} instances, {len(ours[1])} edges"
        else:
            verdict = "differ"
            why = f"a2f: {ours if isinstance(ours, str) else (sorted(ours[0])[:4], len(ours[1]))} | " \
                  f"dvc: {theirs if isinstance(theirs, str) else (sorted(theirs[0])[:4], len(theirs[1]))}"
        tally[verdict] += 1
        print(f"{case.name}: {verdict}: {why}")
    print(" ".join(f"{k}: {v}" for k, v in tally.items()))


if __name__ == "__main__":
    main()
