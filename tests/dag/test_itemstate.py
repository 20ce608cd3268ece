"""Item states from the records (`a2f takes`, `a2f show`): a stat that cannot vouch for a file is settled by its bytes."""

from __future__ import annotations

import os

from dag import spec
from dag.itemstate import States
from tests.conftest import a2f

HOUR_NS = 3600 * 10**9


def _states(ws):
    return States(ws, spec.load(ws)).stage("copy")


def _cold(ws):
    """Forget every cached hash, as in a copied workspace or right after a commit (racy files are not cached)."""
    for name in ("hashcache.json", "pathcache.json"):
        (ws / ".a2f" / name).unlink(missing_ok=True)


def test_an_out_file_newer_than_its_run_with_the_same_bytes_stays_done(ws):
    a2f(ws, "run", check=True)
    _cold(ws)
    out = ws / "copied" / "a" / "take.txt"
    st = out.stat()
    os.utime(out, ns=(st.st_atime_ns, st.st_mtime_ns + HOUR_NS))  # a clock step, or a touch: same bytes
    assert {key: state.state for key, state in _states(ws).items()} == {"a": "done", "b": "done"}


def test_an_out_file_rewritten_with_other_bytes_of_the_same_size_is_modified(ws):
    a2f(ws, "run", check=True)
    _cold(ws)
    out = ws / "copied" / "a" / "take.txt"
    out.write_text("ALPHA")
    st = out.stat()
    os.utime(out, ns=(st.st_atime_ns, st.st_mtime_ns + HOUR_NS))  # rewritten later than the run (not in its second)
    state = _states(ws)["a"]
    assert state.state == "stale" and state.why == "out copied/a/ modified", state
    assert _states(ws)["b"].state == "done"
