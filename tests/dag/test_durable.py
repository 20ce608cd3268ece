"""The durable helpers' place-once folder: the first process to place a content-addressed folder wins."""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path

from dag import durable


def test_a_folder_placed_first_by_another_process_is_kept(tmp_path):
    target = tmp_path / "cache" / "abc"
    with durable.placing_once(target) as tmp:
        (tmp / "data.txt").write_text("first")
    with durable.placing_once(target) as tmp:  # a second writer of the same content-addressed folder
        (tmp / "data.txt").write_text("second")
    assert (target / "data.txt").read_text() == "first"
    assert sorted(p.name for p in target.parent.iterdir()) == ["abc"]  # no temporary folder left


def _fill(target: str, start, n: int) -> None:
    start.wait()
    for i in range(n):
        with durable.placing_once(Path(target) / str(i)) as tmp:
            (tmp / "data.txt").write_text("x" * 10000)


def test_two_processes_filling_the_same_folders_at_once_both_succeed(tmp_path):
    ctx = mp.get_context("spawn")
    start = ctx.Event()
    procs = [ctx.Process(target=_fill, args=(str(tmp_path / "c"), start, 200)) for _ in range(2)]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    assert len(list((tmp_path / "c").iterdir())) == 200
    assert all((tmp_path / "c" / str(i) / "data.txt").read_text() == "x" * 10000 for i in range(200))
