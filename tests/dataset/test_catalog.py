"""The catalog through `a2f add-take`: custom rigs registered, channels checked against a subset's rig, splits pinned and kept."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from capture.rigs import make
from capture.session import Session
from dataset.shards.loader import FrameWindows, RigMismatch, TakeArrays, load_takes
from dataset.shards.splits import assign
from tests.conftest import a2f
from tests.rig_takes import NAMES, write_take
from tests.training.conftest import write_tiny_shards


@pytest.fixture
def ws(tmp_path):
    root = tmp_path / "ws"
    a2f(tmp_path, "init", str(root), "--no-simulator", check=True)
    return root


def _add(ws, src, take, *extra, subset="T1"):
    values, names, audio = src
    return a2f(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--audio", str(audio),
               "--subset", subset, "--take", take, "--fps", "30", *extra)


def test_new_rig_and_subset_are_registered(ws, tmp_path):
    proc = _add(ws, write_take(tmp_path / "a", 0), "a", "--rig", "toy6", "--mouth", "jaw_drop,lip_round")
    assert proc.returncode == 0, proc.stderr
    cat = yaml.safe_load((ws / "catalog.yaml").read_text())
    assert cat["subsets"]["T1"] == {"actor": "T1", "rig": "toy6", "face_region": "full"}
    assert cat["rigs"]["toy6"]["channels"] == NAMES and cat["rigs"]["toy6"]["mouth"] == ["jaw_drop", "lip_round"]
    session = Session.read(ws / "raw" / "T1" / "a")
    assert session.rig == "toy6" and session.audio.locked and session.split is None
    assert json.loads((ws / "raw" / "T1" / "a" / "rig.json").read_text())["channels"] == NAMES


@pytest.mark.parametrize("names, message", [
    (NAMES[:5], "missing channel 'cheek_puff' of rig toy6"),
    (NAMES + ["tongue_out"], "extra channel 'tongue_out': not a channel of rig toy6"),
])
def test_take_that_disagrees_with_its_subsets_rig_is_refused(ws, tmp_path, names, message):
    assert _add(ws, write_take(tmp_path / "a", 0), "a", "--rig", "toy6").returncode == 0
    bad = write_take(tmp_path / "b", 1, names=names)
    proc = _add(ws, bad, "b")
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (ws / "raw" / "T1" / "b").exists()


def test_declared_subset_refuses_another_rig(ws, tmp_path):
    proc = _add(ws, write_take(tmp_path / "a", 0), "a", "--rig", "toy6", subset="F1")
    assert proc.returncode == 2 and "subset F1 is on rig faceshift51, not toy6" in proc.stderr
    assert not (ws / "raw" / "F1").exists() and not (ws / "catalog.yaml").exists()


def test_pinned_split_holds_and_drawn_splits_do_not_move(ws, tmp_path):
    for i in range(3):
        extra = ("--split", "train") if i == 0 else ()
        assert _add(ws, write_take(tmp_path / f"t{i}", i), f"t{i}", "--rig", "toy6", *extra).returncode == 0
    a2f(ws, "run", "shard", check=True, timeout=300)
    before = json.loads((ws / "shards" / "_manifest.json").read_text())
    assert before["pinned"] == ["T1/t0"] and "T1/t0" in before["splits"]["T1"]["train"]
    roles = {t: r for r, ts in before["splits"]["T1"].items() for t in ts}
    assert set(roles.values()) == {"train", "validation", "test"}
    for i in range(3, 6):  # the 3-9 take rule would redraw the small subset; recorded splits keep it
        assert _add(ws, write_take(tmp_path / f"t{i}", i), f"t{i}").returncode == 0
    a2f(ws, "run", "shard", check=True, timeout=300)
    after = json.loads((ws / "shards" / "_manifest.json").read_text())
    again = {t: r for r, ts in after["splits"]["T1"].items() for t in ts}
    assert all(again[t] == r for t, r in roles.items()) and len(again) == 6


def test_small_subset_keeps_recorded_splits_where_a_redraw_would_move_them():
    takes = [f"T/t{i}" for i in range(3)]
    more = takes + [f"T/t{i}" for i in range(3, 6)]
    moved = [s for s in range(50) if any(assign(more, s, 0.15, 0.2)[t] != assign(takes, s, 0.15, 0.2)[t] for t in takes)]
    assert moved  # drawn afresh, adding takes to a small subset moves earlier ones
    first = assign(takes, moved[0], 0.15, 0.2)
    kept = assign(more, moved[0], 0.15, 0.2, recorded=first)
    assert all(kept[t] == first[t] for t in takes) and set(kept.values()) == {"train", "validation", "test"}


def test_mixed_rigs_are_refused(tmp_path):
    write_tiny_shards(tmp_path / "a", subsets=("F1",))
    toy = make("toy6", NAMES)
    takes = load_takes(tmp_path / "a", ["F1"], "train")
    other = TakeArrays("T1/x", "T1", takes[0].features, np.zeros((len(takes[0].valid), 6), np.float32),
                       np.ones((len(takes[0].valid), 6), bool), takes[0].valid, toy.name)
    with pytest.raises(RigMismatch, match=r"takes F1/train-0 \(rig faceshift51, 51 channels\) and T1/x \(rig toy6, 6 channels\) cannot share a batch"):
        FrameWindows(takes + [other])


def test_loader_refuses_subsets_of_two_rigs(tmp_path):
    root = write_tiny_shards(tmp_path / "s", subsets=("F1",))
    manifest = json.loads((root / "_manifest.json").read_text())
    manifest["subsets"]["T1"] = {"actor": "T", "rig": "toy6", "face_region": "full", "simulated": False}
    manifest["rigs"]["toy6"] = make("toy6", NAMES).to_dict()
    (root / "_manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(RigMismatch, match=r"subsets F1 \(rig faceshift51\) and T1 \(rig toy6\) cannot be mixed"):
        load_takes(root, ["F1", "T1"], "train")


def test_unreadable_params_yaml_is_one_line_and_writes_nothing(ws, tmp_path):
    (ws / "params.yaml").write_text((ws / "params.yaml").read_text() + "catalog: [unclosed\n")
    proc = _add(ws, write_take(tmp_path / "a", 0), "a", "--rig", "toy6")
    assert proc.returncode == 2 and "params.yaml: line" in proc.stderr and "invalid YAML" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (ws / "raw" / "T1").exists()


def test_take_is_not_placed_when_the_catalog_cannot_be_written(ws, tmp_path):
    (ws / "catalog.yaml").mkdir()  # as a catalog.yaml that cannot be replaced
    proc = _add(ws, write_take(tmp_path / "a", 0), "a", "--rig", "toy6")
    assert proc.returncode == 2 and "catalog.yaml" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (ws / "raw" / "T1" / "a").exists()



def _csv_take(folder, seed, export_s, audio_s):
    """A timestamped CSV export of rig toy6 lasting `export_s`, its names file and an audio of `audio_s`."""
    values, names, _ = write_take(folder / "export", seed, seconds=export_s)
    _, _, audio = write_take(folder / "audio", seed, seconds=audio_s)
    rows = np.load(values) * 100
    header = "timestamp," + ",".join(NAMES)
    body = "\n".join(f"{i / 30:.6f}," + ",".join(f"{v:.3f}" for v in row) for i, row in enumerate(rows))
    (folder / "export.csv").write_text(header + "\n" + body + "\n")
    return folder / "export.csv", names, audio


def _add_csv(ws, src, take, *extra):
    solver, names, audio = src
    return a2f(ws, "add-take", "--solver", str(solver), "--channel-names", str(names), "--audio", str(audio),
               "--subset", "T1", "--take", take, "--rig", "toy6", *extra)


def test_workspace_import_gap_lets_through_a_take_the_default_refuses(ws, tmp_path):
    src = _csv_take(tmp_path / "a", 0, 8.0, 14.0)  # 6 s apart: over the default 5 s
    refused = _add_csv(ws, src, "a")
    assert refused.returncode == 2 and "import.max_duration_gap_s" in refused.stderr, refused.stderr
    (ws / "params.yaml").write_text((ws / "params.yaml").read_text() + "\nimport:\n  max_duration_gap_s: 7\n")
    proc = _add_csv(ws, src, "a")
    assert proc.returncode == 0, proc.stderr


def test_audio_pre_roll_with_its_audio_offset_is_accepted(ws, tmp_path):
    src = _csv_take(tmp_path / "a", 0, 8.0, 14.0)  # the recorder started 6 s before the export's first frame
    proc = _add_csv(ws, src, "a", "--audio-offset", "-6")
    assert proc.returncode == 0, proc.stderr
    assert Session.read(ws / "raw" / "T1" / "a").audio.first_sample_time == pytest.approx(-6.0)
    a2f(ws, "run", "import", check=True, timeout=300)


def _nothing_added(ws):
    raw = ws / "raw"
    return not raw.exists() or not any(raw.rglob("*"))


def test_audio_over_import_max_bytes_is_refused_before_it_is_copied(ws, tmp_path):
    values, names, audio = write_take(tmp_path / "a", 0)  # 8 s of 16 kHz PCM: 256 kB; the export 12 kB
    (ws / "params.yaml").write_text((ws / "params.yaml").read_text() + "\nimport:\n  max_bytes: 100000\n")
    proc = _add(ws, (values, names, audio), "a", "--rig", "toy6")
    assert proc.returncode == 2 and f"{audio}: " in proc.stderr and "import.max_bytes" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and _nothing_added(ws)


def test_audio_larger_than_its_header_declares_is_refused_before_it_is_copied(ws, tmp_path):
    values, names, audio = write_take(tmp_path / "a", 0)
    with open(audio, "ab") as fh:  # a header that lies: 8 s declared, 64 MB more behind it
        fh.truncate(audio.stat().st_size + (64 << 20))
    proc = _add(ws, (values, names, audio), "a", "--rig", "toy6")
    assert proc.returncode == 2 and f"{audio}: " in proc.stderr and "header" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and _nothing_added(ws)
