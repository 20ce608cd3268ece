"""Record commands started at the same moment (real subprocesses): none loses another's write, none replaces a take."""

from __future__ import annotations

import pytest

from dag import yamlio
from tests.concurrent_records import Workspace, start


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Workspace:
    """The workspace of BASE takes, built once; each test changes its own clone."""
    return Workspace(tmp_path_factory.mktemp("records"))


def test_concurrent_accepts_are_all_recorded(base, tmp_path):
    w = base.clone(tmp_path)
    for r in range(3):
        verb = "accept" if r % 2 == 0 else "revoke"
        extra = ["--gate", "max_offset_s", "--reason", "checked"] if verb == "accept" else []
        procs = [start([str(w.ws), "qa", verb, f"T1/b{j}", *extra]) for j in range(6)]
        outs = [p.communicate(timeout=300) for p in procs]
        assert all(p.returncode == 0 for p in procs), outs
        accept = (yamlio.load_file(w.ws / "params.yaml")["qa"]["accept"]) or {}
        assert sorted(accept) == ([f"T1/b{j}" for j in range(6)] if verb == "accept" else []), (r, sorted(accept))


def test_concurrent_add_takes_keep_every_subset_and_one_take_per_name(base, tmp_path):
    w = base.clone(tmp_path)
    for r in range(2):
        new = [w._cmd("add-new", r, i, []) for i in range(3)]
        dup = [w._cmd("add-dup", r, i, []) for i in range(3)]
        procs = [start(c.args) for c in new + dup]
        outs = [p.communicate(timeout=300) for p in procs]
        assert all(p.returncode == 0 for p in procs[:3]), outs[:3]
        won = [c for c, p in zip(dup, procs[3:]) if p.returncode == 0]
        assert len(won) == 1, outs[3:]  # the others: "a take of that name exists"
        assert all("a take of that name exists" in e for p, (_, e) in zip(procs[3:], outs[3:]) if p.returncode)
        subsets = yamlio.load_file(w.ws / "catalog.yaml")["subsets"]
        assert {c.target.split("/")[0] for c in new} <= set(subsets)
        assert (w.ws / "raw" / won[0].target / "solver.npy").read_bytes() == won[0].export.read_bytes()


def test_rounds_of_mixed_commands_lose_no_write(base, tmp_path):
    w = base.clone(tmp_path)
    for r in range(3):
        res = w.round(4, r)
        assert not res.lost and not res.broken, (r, res)
    final = w.final_import()
    assert final.returncode == 0, final.stderr
