"""Rounds of N real `a2f` commands started at once on one small workspace (add-take of new and existing subsets,
two add-takes of one name, qa accept/revoke, attach-solver --replace, a run of import), then the check that every
record is whole and every command's effect is present, or that it was refused: a non-zero exit and one line.

Used by tests/dataset/test_concurrency.py (a few rounds) and bench/concurrency.py (the campaign).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tests.rig_takes import NAMES, write_take

REPO = Path(__file__).resolve().parents[1]
KINDS = ("add-new", "accept", "add-existing", "attach", "add-dup", "revoke", "run", "add-dup")
BASE = 8  # takes T1/b0..b7 added at setup: targets of accept, revoke and attach
SECONDS = 2.0


@dataclass
class Cmd:
    """One command of a round and what it should leave when it succeeds."""

    kind: str
    args: list[str]
    target: str = ""  # SUBSET/TAKE
    export: Path | None = None  # the export an add-take or attach should leave in the take
    names: list[str] | None = None


@dataclass
class Result:
    """What one round found."""

    commands: int = 0
    succeeded: int = 0
    refused: dict = field(default_factory=dict)  # reason -> count
    lost: list = field(default_factory=list)  # a success whose effect is missing
    broken: list = field(default_factory=list)  # a record not whole, a traceback, an unexpected refusal


class Workspace:
    """A workspace without a simulator, rig toy6 and subset T1 of BASE takes; the acceptances it should hold."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.ws = root / "ws"
        self.src = root / "src"
        self.accepted: set[str] = set()
        self.serial = 0
        run([str(self.ws.parent), "init", str(self.ws), "--no-simulator"], check=True)
        for j in range(BASE):
            values, names, audio = self.source(names=NAMES)
            run([str(self.ws), "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
                 "--subset", "T1", "--take", f"b{j}", "--fps", "30", "--rig", "toy6"], check=True)

    def clone(self, root: Path) -> Workspace:
        """A copy of this workspace under `root` (its records, acceptances and export count as they are), to change
        while this one stays as it is: the BASE takes are added once for many tests."""
        other = Workspace.__new__(Workspace)
        other.root, other.ws, other.src = root, root / "ws", root / "src"
        other.accepted, other.serial = set(self.accepted), self.serial
        shutil.copytree(self.ws, other.ws, symlinks=True)
        return other

    def source(self, names: list[str] | None = None) -> tuple[Path, Path, Path]:
        """A new small synthetic export (its own values) with its names file and audio."""
        self.serial += 1
        folder = self.src / f"s{self.serial}"
        return write_take(folder, self.serial, seconds=SECONDS, names=names or NAMES)

    def plan(self, n: int, r: int) -> list[Cmd]:
        """N commands of round `r`: the kinds in turn, shifted by the round so every mix comes up."""
        cmds = []
        free = [f"T1/b{j}" for j in range(BASE)]
        for i in range(n):
            kind = KINDS[(r + i) % len(KINDS)]
            if kind == "revoke" and not (set(free) & self.accepted):
                kind = "accept"
            if kind == "accept" and not (set(free) - self.accepted):
                kind = "revoke"
            cmds.append(self._cmd(kind, r, i, free))
        return cmds

    def _cmd(self, kind: str, r: int, i: int, free: list[str]) -> Cmd:
        ws = str(self.ws)
        if kind.startswith("add"):
            subset, take = {"add-new": (f"N{r}x{i}", "t"), "add-existing": ("T1", f"r{r}x{i}"),
                            "add-dup": ("T1", f"dup{r}")}[kind]
            values, names, audio = self.source()
            return Cmd(kind, [ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio",
                              str(audio), "--subset", subset, "--take", take, "--fps", "30", "--rig", "toy6"],
                       f"{subset}/{take}", values, NAMES)
        if kind in ("accept", "revoke"):
            pool = [t for t in free if (t in self.accepted) == (kind == "revoke")]
            take = pool[0]
            free.remove(take)
            extra = ["--gate", "max_offset_s", "--reason", f"round {r}: checked \"by ear\" ✓"] if kind == "accept" else []
            return Cmd(kind, [ws, "qa", kind, take, *extra], take)
        if kind == "attach":
            take = free.pop()
            names = list(reversed(NAMES)) if (r + i) % 2 else list(NAMES)
            values, names_file, _ = self.source(names=names)
            return Cmd(kind, [ws, "attach-solver", str(self.ws / "raw" / take), str(values), "--channel-names",
                              str(names_file), "--replace"], take, values, names)
        return Cmd("run", [ws, "run", "import"])

    def round(self, n: int, r: int) -> Result:
        """Start N commands at once, wait for all, and check what they left."""
        cmds = self.plan(n, r)
        procs = [start(c.args) for c in cmds]
        outs = [p.communicate(timeout=600) for p in procs]
        res = Result(commands=n)
        winners: dict[str, Cmd] = {}
        for cmd, proc, (out, err) in zip(cmds, procs, outs):
            if proc.returncode == 0:
                res.succeeded += 1
                if cmd.kind.startswith("add"):
                    if cmd.target in winners:
                        res.broken.append(f"{cmd.target}: two add-takes of one name both succeeded")
                    winners[cmd.target] = cmd
                if cmd.kind == "accept":
                    self.accepted.add(cmd.target)
                if cmd.kind == "revoke":
                    self.accepted.discard(cmd.target)
                self._check_effect(cmd, res)
                continue
            lines = err.strip().splitlines()
            reason = refusal(cmd, proc.returncode, lines)
            if reason is None:
                res.broken.append(f"{cmd.kind} exited {proc.returncode}: {err.strip()[-300:]}")
            else:
                res.refused[reason] = res.refused.get(reason, 0) + 1
        self._check_records(res)
        return res

    def _check_effect(self, cmd: Cmd, res: Result) -> None:
        if cmd.kind == "run":
            return
        take = self.ws / "raw" / cmd.target
        if cmd.kind in ("accept", "revoke"):
            return  # checked against the whole set in _check_records
        if not (take / "session.json").is_file():
            res.lost.append(f"{cmd.kind} {cmd.target}: no take folder")
            return
        from capture.session import Session

        session = Session.read(take)
        want = hashlib.sha256(cmd.export.read_bytes()).hexdigest()
        have = hashlib.sha256((take / session.solver).read_bytes()).hexdigest() if (take / session.solver).is_file() else ""
        names = np.load(take / "solver_names.npy").tolist() if (take / "solver_names.npy").is_file() else None
        if have != want or names != cmd.names:
            res.lost.append(f"{cmd.kind} {cmd.target}: the take holds another export or names file")

    def _check_records(self, res: Result) -> None:
        """catalog.yaml, params.yaml and every take whole; the acceptances exactly those recorded; no temp left."""
        from capture.session import Session, SessionError
        from dag import yamlio
        from dag.errors import InputError
        from dataset import catalog as K
        try:
            cat = K.load(self.ws)
            doc = yamlio.load_file(self.ws / "params.yaml") or {}
        except InputError as exc:
            res.broken.append(f"records: {exc}")
            return
        have = set(((doc.get("qa") or {}).get("accept") or {}))
        if have != self.accepted:
            res.lost.append(f"qa.accept: {sorted(have ^ self.accepted)} differ from the commands that succeeded")
        for folder in sorted((self.ws / "raw").glob("*/*")):
            if folder.name.startswith(".") or "a2f-" in folder.name:
                res.broken.append(f"{folder.relative_to(self.ws)}: a temporary folder left behind")
                continue
            try:
                session = Session.read(folder)
            except SessionError as exc:
                res.broken.append(str(exc))
                continue
            if session.subset not in cat.subsets:
                res.lost.append(f"{folder.relative_to(self.ws)}: subset {session.subset} missing from the catalog")
        left = [p.name for p in self.ws.iterdir() if "a2f-w" in p.name or "a2f-old" in p.name]
        if left:
            res.broken.append(f"temporary files left in the workspace: {left}")

    def final_import(self) -> subprocess.CompletedProcess:
        """One `a2f run import` after the rounds: every take's records read back whole."""
        return run([str(self.ws), "run", "import"])


def refusal(cmd: Cmd, code: int, lines: list[str]) -> str | None:
    """The kind of an expected refusal (one `a2f: error:` line), or None when the failure is not one."""
    if len(lines) != 1 or not lines[0].startswith("a2f: error: "):
        return None
    if code == 3:
        return "busy"
    if cmd.kind == "add-dup" and code == 2 and "a take of that name exists" in lines[0]:
        return "exists"
    return None


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(REPO), A2F_RECORDS_WAIT_S=os.environ.get("A2F_RECORDS_WAIT_S", "120"))


def start(args: list[str]) -> subprocess.Popen:
    """`a2f -C WS ...` started, not waited for."""
    ws, *rest = args
    return subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", ws, *rest], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env())


def run(args: list[str], check: bool = False) -> subprocess.CompletedProcess:
    """`a2f -C WS ...` run to its end."""
    ws, *rest = args
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", ws, *rest], capture_output=True, text=True,
                          env=_env(), timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"a2f {' '.join(rest)} exited {proc.returncode}: {proc.stderr}")
    return proc
