"""The rig check of a take's export (dataset/ingest/takerig.py) through `a2f add-take --channel-names`."""

from __future__ import annotations

import json

from tests.conftest import a2f
from tests.rig_takes import NAMES, write_take


def test_space_padded_channel_names_match_the_rig_they_registered(tmp_path):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    names = tmp_path / "names.csv"
    names.write_text(", ".join(NAMES) + "\n")  # `jaw_drop, lip_round, ...`: the rig keeps the names stripped
    for take in ("a", "b"):
        values, _, audio = write_take(tmp_path / take, 0, seconds=2)
        proc = a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
                   "--subset", "T1", "--take", take, "--fps", "30", "--rig", "toy6")
        assert proc.returncode == 0, proc.stderr
    rig = json.loads((ws / "raw" / "T1" / "b" / "rig.json").read_text())
    assert rig["channels"] == NAMES
