"""The promise, measured: the same inputs give byte-identical outputs anywhere, and a run killed at any moment
reruns to exactly the outputs of a clean run (the short version of bench/faults.py)."""

from __future__ import annotations

import shutil

import pytest

from tests import campaign as C


@pytest.fixture(scope="module")
def template(campaign_template):
    """A built workspace that has never run (copied for each trial; shared with tests/dag/test_ray.py)."""
    return campaign_template


@pytest.fixture(scope="module")
def clean(campaign_clean):
    """The outputs of one clean run with -j 2 (shared with tests/dag/test_ray.py)."""
    return campaign_clean


def test_same_params_give_identical_outputs_in_another_folder_with_other_jobs(template, clean, tmp_path):
    ws = C.copy_workspace(template, tmp_path / "elsewhere" / "deeper" / "ws")
    proc = C.run(ws, jobs=1)
    assert proc.returncode == 0, proc.stderr
    assert C.differences(clean, C.outputs(ws)) == []
    assert any(k.startswith("fixtures/") and k.endswith("audio.wav") for k in clean)  # the simulator's audio too
    raw = (ws / "raw" / "F1" / "sim-000" / "session.json").read_text()
    assert str(tmp_path) not in raw and '"fixture": "fixtures/F1/sim-000"' in raw


@pytest.mark.parametrize("point", ["hash:30", "start:features:2", "progress:train:2", "commit:6", "delay:4.0"])
def test_killed_run_reruns_to_the_clean_outputs(template, clean, tmp_path, point):
    ws = C.copy_workspace(template, tmp_path / "ws")
    if point.startswith("delay:"):
        how = C.kill_at(ws, delay_s=float(point.split(":")[1]))
    else:
        how = C.kill_at(ws, point=point)
    assert how.startswith("killed"), f"{point}: the run was not killed ({how})"
    assert C.unvouched(ws) == []  # the lock never vouches for data that is not there
    proc = C.run(ws)
    assert proc.returncode == 0, proc.stderr
    assert C.differences(clean, C.outputs(ws)) == []
    shutil.rmtree(ws)
