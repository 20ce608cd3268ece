"""A small real workspace for the daily-surface tests: 45 s simulated takes (good ones, one whose audio is shifted
300 ms with its clock data removed, one with 40 % tracker loss), through every stage to reports/index.html."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import yaml

from tests.campaign import TINY
from tests.conftest import a2f

GOOD = ["F1/sim-000", "F1/sim-001", "F1/sim-002", "M1/sim-000", "M1/sim-001", "M1/sim-002"]
SHIFTED, LOST = "F1/shift300", "F1/loss40"


def shifted(raw: Path, src: str, name: str, shift_s: float = 0.3) -> Path:
    """A copy of a take whose audio stamp is `shift_s` late and whose audio clock record is gone."""
    dest = _copy(raw, src, name)
    session = json.loads((dest / "session.json").read_text())
    session["audio"]["first_sample_time"] += shift_s
    (dest / "session.json").write_text(json.dumps(session, indent=2))
    (dest / "audio_clock.csv").unlink()
    return dest


def tracker_loss(raw: Path, src: str, name: str, fraction: float = 0.4, seed: int = 0) -> Path:
    """A copy of a take whose solver lost tracking in bursts covering `fraction` of its rows."""
    dest = _copy(raw, src, name)
    lines = (dest / "solver.csv").read_text().splitlines()
    col = lines[0].split(",").index("tracking")
    lost = np.zeros(len(lines) - 1, bool)
    rng = np.random.default_rng(seed)
    while lost.mean() < fraction:
        start = int(rng.integers(0, len(lost)))
        lost[start:start + int(rng.integers(5, 60))] = True
    rows = [lines[0]]
    for flag, line in zip(lost, lines[1:]):
        cells = line.split(",")
        cells[col] = "0" if flag else cells[col]
        rows.append(",".join(cells))
    (dest / "solver.csv").write_text("\n".join(rows) + "\n")
    return dest


def _copy(raw: Path, src: str, name: str) -> Path:
    dest = raw / src.split("/")[0] / name
    shutil.copytree(raw / src, dest)
    session = json.loads((dest / "session.json").read_text())
    session["take_id"] = name
    (dest / "session.json").write_text(json.dumps(session, indent=2))
    return dest


def build(ws: Path) -> Path:
    """Write the workspace and run it to the end (tiny models, preview on)."""
    a2f(ws.parent, "init", str(ws), "--no-simulator", check=True)
    a2f(ws, "simulate", str(ws / "raw"), "--subsets", "F1,M1", "--minutes", "2.2", "--take-seconds", "45",
        "--video", "none", "-j", "2", check=True)
    shifted(ws / "raw", "F1/sim-000", SHIFTED.split("/")[1])
    tracker_loss(ws / "raw", "F1/sim-000", LOST.split("/")[1])
    params = yaml.safe_load((ws / "params.yaml").read_text())
    params["train"]["profile"] = "tiny"
    params["train"]["profiles"]["tiny"] = TINY
    text = (ws / "params.yaml").read_text()
    head, _, _ = text.partition("\ntrain:\n")
    rest = yaml.safe_dump({k: params[k] for k in list(params)[list(params).index("train"):]}, sort_keys=False)
    (ws / "params.yaml").write_text(head + "\n" + rest)  # the qa block above keeps its comments
    a2f(ws, "run", "-j", "2", check=True, timeout=900)
    return ws


def copy(src: Path, dest: Path) -> Path:
    """A copy of a built workspace to change (the shared one stays as built)."""
    shutil.copytree(src, dest, symlinks=True)
    return dest
