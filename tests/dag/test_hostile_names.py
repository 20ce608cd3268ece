"""Take and subset names with spaces, quotes, '..', unicode and leading dashes: refused in one line where a name is
given on the command line, processed end to end where a take folder already has such a name."""

from __future__ import annotations

import json
import shutil

import pytest

from tests.conftest import a2f
from tests.rig_takes import write_take

HOSTILE = ["a b", "-rf", "ünïcödé", "q'uo\"te", "semi;colon", "x..y", "$(echo hi)"]


@pytest.mark.parametrize("flag", ["--take", "--subset"])
@pytest.mark.parametrize("name", ["a b", "-rf", "ünï", "q'uote", "..", "../up", "a/b", ""])
def test_hostile_names_on_the_command_line_are_refused_in_one_line(tmp_path, flag, name):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    values, names, audio = write_take(tmp_path / "export", 1)
    args = {"--take": "t1", "--subset": "X1", flag: name}
    proc = a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
               "--rig", "toy6", "--fps", "30", f"--subset={args['--subset']}", f"--take={args['--take']}")
    assert proc.returncode == 2, proc.stdout
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert not (ws / "raw").exists() or not any((ws / "raw").rglob("session.json"))


def test_take_folders_with_hostile_names_go_through_every_dataset_stage(tmp_path):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    values, names, audio = write_take(tmp_path / "export", 1)
    a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio), "--rig", "toy6",
        "--fps", "30", "--mouth", "jaw_drop", "--subset", "X1", "--take", "base", check=True)
    base = ws / "raw" / "X1" / "base"
    for name in HOSTILE:  # copied in by hand, as a studio's archive might hold them
        shutil.copytree(base, base.with_name(name))
        doc = json.loads((base.with_name(name) / "session.json").read_text())
        doc["take_id"] = name
        (base.with_name(name) / "session.json").write_text(json.dumps(doc))
    proc = a2f(ws, "run", "shard", "-j", "2", timeout=300)
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((ws / "shards" / "_manifest.json").read_text())
    takes = {t for split in manifest["splits"]["X1"].values() for t in split}
    assert takes == {f"X1/{n}" for n in ["base", *HOSTILE]}
    for name in HOSTILE:
        assert (ws / "features" / "X1" / name).is_dir() and not (ws / "features" / "X1" / name).is_symlink()
    assert not (tmp_path / "hi").exists() and not list(ws.glob("*hi*"))  # nothing was run as a shell would
    assert "Everything is up to date." in a2f(ws, "status", "shard", check=True).stdout


def test_a_usage_error_is_one_line(tmp_path):
    proc = a2f(tmp_path, "add-take", "--solver", "x.csv", "--take", "-rf")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "see a2f add-take -h" in proc.stderr
