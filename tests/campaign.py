"""A small but complete pipeline for the fault campaign and the reproducibility test: simulated takes plus one
external take, from fixtures to reports/, and byte-for-byte comparison of every output.

Used by tests/dag/test_faults.py (a few trials) and bench/faults.py (the full campaign).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
TAKES = ["F1/sim-000", "F1/sim-001", "F1/sim-002"]
TINY = {"epochs": 2, "lr": 0.003, "batch_runs": 4, "run_length": 25, "w2": 0.1, "patience": 8, "seed": 0,
        "threads": 1, "hmm": {"states": 4, "components": 2, "audio_features": 13},
        "models": ["bilstm_attn_8", "hmm", "mean_pose"]}
# what may differ between two runs of the same inputs: when an item finished and how long it took (pipelines.lock),
# and what lives outside the results (logs, the hash cache, the workspace mutex)
TIMESTAMP_FIELDS = ("finished", "duration_s")
NOT_OUTPUTS = ("logs", ".a2f")


def cli(ws: Path, *args: str, timeout: float = 600, **popen) -> subprocess.CompletedProcess:
    """Run `a2f -C ws ARGS` in a new process group (so a kill can take the runner and its workers)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), *args], capture_output=True, text=True,
                          timeout=timeout, env=env, start_new_session=True, **popen)


def build(ws: Path, external: Path | None = None) -> Path:
    """A fresh workspace: three 8 s simulated takes of F1 (no video), one external Faceshift export, tiny models."""
    proc = cli(ws.parent, "init", str(ws))
    assert proc.returncode == 0, proc.stderr
    params = yaml.safe_load((ws / "params.yaml").read_text())
    params["capture"].update(takes=TAKES, take_seconds=8, video="none")
    params["train"]["profile"] = "tiny"
    params["train"]["profiles"]["tiny"] = TINY
    params["evaluate"]["preview"] = False
    params["qa"]["min_offset_z"] = None  # 8 s takes are too short for a confident sync check (z < 4): gate off, declared
    (ws / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    source = external or make_external(ws.parent / "external")
    proc = cli(ws, "add-take", "--solver", str(source / "solver.csv"), "--audio", str(source / "audio.wav"),
               "--subset", "F1", "--take", "ext", "--split", "train")
    assert proc.returncode == 0, proc.stderr
    return ws


def make_external(folder: Path) -> Path:
    """A Faceshift-style export with its audio, as another studio's rig would hand it over (simulated, seed 7)."""
    take = folder / "F1" / "sim-000"
    if not (take / "solver.csv").is_file():
        proc = cli(folder.parent, "simulate", str(folder), "--subsets", "F1", "--minutes", "0.134",
                   "--take-seconds", "8", "--seed", "7", "--video", "none")
        assert proc.returncode == 0, proc.stderr
    return take


def run(ws: Path, jobs: int = 2, timeout: float = 600) -> subprocess.CompletedProcess:
    """`a2f run -j JOBS` to completion."""
    return cli(ws, "run", "-j", str(jobs), timeout=timeout)


def outputs(ws: Path) -> dict[str, str]:
    """sha256 of every file in the workspace that is a result (pipelines.lock with its timestamp fields blanked)."""
    found: dict[str, str] = {}
    for path in sorted(ws.rglob("*")):
        rel = path.relative_to(ws)
        if rel.parts[0] in NOT_OUTPUTS or not path.is_file() or path.is_symlink():
            continue
        data = path.read_bytes()
        if rel.as_posix() == "pipelines.lock":
            data = blank_timestamps(data)
        found[rel.as_posix()] = hashlib.sha256(data).hexdigest()
    return found


def blank_timestamps(lock: bytes) -> bytes:
    """pipelines.lock with the declared timestamp fields set to null."""
    doc = yaml.safe_load(lock)

    def scrub(node):
        if isinstance(node, dict):
            return {k: (None if k in TIMESTAMP_FIELDS else scrub(v)) for k, v in node.items()}
        if isinstance(node, list):
            return [scrub(v) for v in node]
        return node

    return json.dumps(scrub(doc), sort_keys=True).encode()


def differences(a: dict[str, str], b: dict[str, str]) -> list[str]:
    """Paths missing on either side or with different content."""
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def kill_at(ws: Path, delay_s: float | None = None, point: str | None = None, timeout: float = 600) -> str:
    """Start `a2f run -j 2` and SIGKILL its whole process group after `delay_s`, or at a named fault point
    (A2F_KILL_AT=point:n, see dag/faults.py); returns how the run ended."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    if point:
        env["A2F_KILL_AT"] = point
    proc = subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", str(ws), "run", "-j", "2"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        proc.wait(timeout=delay_s if delay_s is not None else timeout)
        return f"finished (exit {proc.returncode})" if proc.returncode >= 0 else f"killed by signal {-proc.returncode}"
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return "killed"
    finally:
        _reap(proc.pid)


def _reap(pgid: int) -> None:
    """Make sure no process of the killed group outlives the trial."""
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return
        try:
            os.killpg(pgid, signal.SIGKILL)
        except ProcessLookupError:
            return
        time.sleep(0.05)


def copy_workspace(src: Path, dst: Path) -> Path:
    """A copy of a workspace (links kept as links)."""
    shutil.copytree(src, dst, symlinks=True)
    return dst


def unvouched(ws: Path) -> list[str]:
    """Outs whose lock entry does not match what is on disk (the lock vouching for lost or torn data)."""
    from dag.hashing import HashCache

    doc = yaml.safe_load((ws / "pipelines.lock").read_text()) if (ws / "pipelines.lock").exists() else None
    cache = HashCache(ws)
    cache._entries.clear()  # hash every byte again: the check must not trust the cache
    bad = []
    for stage in ((doc or {}).get("stages") or {}).values():
        entries = list((stage.get("items") or {}).values()) if "items" in stage else [stage]
        for entry in entries:
            for out in entry.get("outs") or []:
                if cache.hash_path(out["path"]).hash != out["hash"]:
                    bad.append(out["path"])
    return bad
