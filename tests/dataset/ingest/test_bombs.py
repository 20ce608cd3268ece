"""Size bombs through the real CLI (a few of bench/bombs.py's cases): each ends in one line, nothing is added, and
the command's peak RSS stays near a good take's. RLIMIT_AS caps each command, so a regression fails fast."""

from __future__ import annotations

import os
import shutil

import pytest

from tests import bombs as B
from tests.conftest import REPO, a2f
from tests.rig_takes import write_take

ENV = dict(os.environ, PYTHONPATH=str(REPO))
CAP = 3 << 30  # address space per command: a good add-take maps about 1.4 GB; a decoded bomb needs far more
SLACK_KB = 64 << 10  # allocator and import noise over the good take's peak


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    """A workspace, a good 12 s take's files, and the peak RSS (kB) of adding it."""
    root = tmp_path_factory.mktemp("bombs")
    ws = root / "ws"
    a2f(root, "init", str(ws), "--no-simulator", check=True)
    values, names, audio = write_take(root / "good", 0, seconds=12)
    good = B.measure(B.a2f_args(ws, "add-take", "--solver", str(values), "--channel-names", str(names), "--rig", "toy6",
                                "--fps", "30", "--audio", str(audio), "--subset", "ST1", "--actor", "anna", "--take", "good"),
                     address_space=CAP, env=ENV)
    assert good["rc"] == 0, good["lines"]
    return ws, root / "good", good["peak_kb"]


def _refused(ws, result, *named) -> str:
    assert result["rc"] == 2 and not result["traceback"] and len(result["lines"]) == 1, result["lines"]
    line = result["lines"][0]
    assert all(str(n) in line for n in named), line
    assert sorted(p.name for p in (ws / "raw" / "ST1").iterdir()) == ["good"]  # nothing added
    return line


def _add(ws, solver, audio, take, *extra):
    return B.measure(B.a2f_args(ws, "add-take", "--solver", str(solver), "--audio", str(audio), "--subset", "ST1",
                                "--take", take, *extra), address_space=CAP, env=ENV)


def test_npz_bomb_is_refused_from_its_header_naming_export_and_audio(studio, tmp_path):
    ws, good, baseline = studio
    bomb = B.npz_bomb(tmp_path / "bomb.npz", 20_000_000, 6)  # 0.96 GB of float64 frames (185 h at 30 fps), 4 MB
    result = _add(ws, bomb, good / "audio.wav", "bomb", "--fps", "30")
    line = _refused(ws, result, bomb, good / "audio.wav")
    assert "20000000 frames at 30 fps" in line
    assert result["peak_kb"] < baseline + SLACK_KB


def test_attach_solver_refuses_an_npz_bomb_before_reading_it(studio, tmp_path):
    ws, _, baseline = studio
    take = ws / "raw" / "ST1" / "good"
    before = {p.name: p.read_bytes() for p in take.iterdir()}
    bomb = B.npz_bomb(tmp_path / "bomb.npz", 20_000_000, 6)
    result = B.measure(B.a2f_args(ws, "attach-solver", str(take), str(bomb), "--fps", "30", "--replace"),
                       address_space=CAP, env=ENV)
    _refused(ws, result, bomb, take / "audio.wav")
    assert {p.name: p.read_bytes() for p in take.iterdir()} == before
    assert result["peak_kb"] < baseline + SLACK_KB


def test_audio_25x_longer_than_its_take_is_refused(studio, tmp_path):
    ws, good, baseline = studio
    audio = B.audio_long(tmp_path / "long.flac", 300, 8, 16000)  # 300 s, 8 channels, against a 12 s export
    result = _add(ws, good / "values.npy", audio, "long", "--fps", "30")
    _refused(ws, result, good / "values.npy", audio)
    assert result["peak_kb"] < baseline + SLACK_KB


def test_csv_with_rows_for_hours_is_refused_before_it_is_parsed(studio, tmp_path):
    ws, good, baseline = studio
    csv = B.csv_long(tmp_path / "long.csv", 400_000, ["jaw_drop", "lip_round", "lip_wide", "brow_up_l", "brow_up_r",
                                                      "cheek_puff"])  # 3.7 h of rows
    result = _add(ws, csv, good / "audio.wav", "rows")
    _refused(ws, result, csv, good / "audio.wav")
    assert result["peak_kb"] < baseline + SLACK_KB


def test_csv_with_thousands_of_columns_is_refused_at_line_1(studio, tmp_path):
    ws, good, _ = studio
    csv = B.csv_wide(tmp_path / "wide.csv", 5000)
    result = _add(ws, csv, good / "audio.wav", "wide")
    assert "line 1: 5004 columns" in _refused(ws, result, csv)


def test_csv_row_of_megabytes_is_refused_without_reading_it_whole(studio, tmp_path):
    ws, good, baseline = studio
    csv = tmp_path / "line.csv"
    csv.write_text("timestamp,frame,tracking,jaw_drop\n0.0,0,1," + "1" * (4 << 20) + "\n")  # over pyarrow's 1 MB block
    result = _add(ws, csv, good / "audio.wav", "line", "--rig", "toy6")
    assert "line 2 is longer than 65536 characters" in _refused(ws, result, csv)
    assert result["peak_kb"] < baseline + SLACK_KB


def test_channel_names_file_of_megabytes_is_refused_from_its_size(studio, tmp_path):
    ws, good, _ = studio
    names = tmp_path / "names.txt"
    names.write_text("jaw_drop\n" * (1 << 18))  # 2.4 MB of names (one per line)
    result = _add(ws, good / "values.npy", good / "audio.wav", "names", "--fps", "30", "--rig", "toy6",
                  "--channel-names", str(names))
    assert "larger than 1 MiB" in _refused(ws, result, names)


def test_run_refuses_an_audio_clock_of_more_stamps_than_samples_allow(studio, tmp_path):
    ws, _, baseline = studio
    take = ws / "raw" / "ST1" / "clock"
    shutil.copytree(ws / "raw" / "ST1" / "good", take)
    (take / "session.json").write_text((take / "session.json").read_text().replace('"good"', '"clock"'))
    with open(take / "audio_clock.csv", "w", encoding="utf-8") as fh:  # 1.2 M stamps for 192,000 samples
        fh.write("sample,time\n" + "".join(f"{i},{i / 16000:.6f}\n" for i in range(1_200_000)))
    try:
        result = B.measure(B.a2f_args(ws, "run", "align@ST1/clock"), address_space=CAP, env=ENV)
    finally:
        shutil.rmtree(take)
    assert result["rc"] == 1 and not result["traceback"], result["lines"]
    assert result["lines"][-1].startswith("a2f: error: failed: align@ST1/clock: ") and "audio_clock.csv: over" in result["lines"][-1]
    assert result["peak_kb"] < baseline + SLACK_KB


def test_run_refuses_a_take_whose_audio_was_swapped_for_a_long_one(studio, tmp_path):
    ws, good, baseline = studio
    take = ws / "raw" / "ST1" / "swapped"
    shutil.copytree(ws / "raw" / "ST1" / "good", take)
    (take / "session.json").write_text((take / "session.json").read_text().replace('"good"', '"swapped"'))
    B.audio_long(take / "audio.wav", 300, 8, 16000, "WAV")
    try:
        result = B.measure(B.a2f_args(ws, "run", "align@ST1/swapped"), address_space=CAP, env=ENV)
    finally:
        shutil.rmtree(take)
    assert result["rc"] == 1 and not result["traceback"], result["lines"]
    assert any("solver.npy" in ln and "audio.wav" in ln and "300.0 s" in ln for ln in result["lines"]), result["lines"]
    assert result["peak_kb"] < baseline + SLACK_KB


def _status_peak(ws):
    result = B.measure(B.a2f_args(ws, "status"), address_space=CAP, env=ENV)
    assert not result["traceback"], result["lines"]
    return result


def test_status_refuses_an_oversized_params_yaml_from_its_size(studio, tmp_path):
    ws, _, _ = studio
    baseline = _status_peak(ws)["peak_kb"]
    copy = tmp_path / "ws"
    shutil.copytree(ws, copy)
    with open(copy / "params.yaml", "a", encoding="utf-8") as fh:
        fh.write("\nfiller: '" + "x" * (80 << 20) + "'\n")
    result = _status_peak(copy)
    assert result["rc"] == 2 and result["lines"] == ["a2f: error: params.yaml: larger than 64 MiB"]
    assert result["peak_kb"] < baseline + SLACK_KB


def test_status_does_not_read_an_oversized_session_json_whole(studio, tmp_path):
    ws, _, _ = studio
    baseline = _status_peak(ws)["peak_kb"]
    copy = tmp_path / "ws"
    shutil.copytree(ws, copy)
    (copy / "raw" / "ST1" / "good" / "session.json").write_text('{"actor_id": "anna", "script": "' + "x" * (100 << 20) + '"}')
    result = _status_peak(copy)
    assert result["rc"] == 0 and result["peak_kb"] < baseline + SLACK_KB

