"""A full disk (a tmpfs of a few MB): the stage that runs out of space fails with one line, earlier outputs and
their lock entries stay intact, and once space is freed the rerun completes."""

from __future__ import annotations

import os
import subprocess

import pytest

from tests import campaign as C
from tests.conftest import a2f
from tests.rig_takes import write_take


@pytest.fixture()
def small_disk(tmp_path):
    """A 3 MB tmpfs mounted for the test (skips, naming why, where mounting is not allowed)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip() or 'mount exited ' + str(proc.returncode)})")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _add(ws, tmp_path, take, seed):
    values, names, audio = write_take(tmp_path / f"export-{take}", seed)
    return a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
               "--rig", "toy6", "--fps", "30", "--mouth", "jaw_drop", "--subset", "X1", "--take", take)


def test_out_of_space_fails_one_stage_and_keeps_earlier_outputs(small_disk, tmp_path):
    ws = small_disk / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    assert _add(ws, tmp_path, "t1", 1).returncode == 0
    a2f(ws, "run", "features", check=True)
    before = C.outputs(ws)
    lock_before = (ws / "pipelines.lock").read_bytes()
    assert _add(ws, tmp_path, "t2", 2).returncode == 0
    free = os.statvfs(small_disk).f_bavail * os.statvfs(small_disk).f_frsize
    filler = small_disk / "filler"
    filler.write_bytes(b"\0" * max(0, free - 200_000))  # room for the small outputs, not for aligned audio
    proc = a2f(ws, "run", "features")
    assert proc.returncode != 0
    assert "No space left on device" in proc.stderr and "Traceback" not in proc.stderr
    after = C.outputs(ws)
    assert {k: v for k, v in after.items() if "/t2/" not in k and k != "pipelines.lock"} == \
           {k: v for k, v in before.items() if k != "pipelines.lock"}
    lock_after = (ws / "pipelines.lock").read_bytes()
    assert all(line in lock_after.decode() for line in lock_before.decode().splitlines() if "X1/t1" in line)
    filler.unlink()
    a2f(ws, "run", "features", check=True)
    assert (ws / "features" / "X1" / "t2").is_dir()
