"""Live Link Face take folders and zip exports through `a2f add-take --livelink` and `a2f add-takes`: take folders
built in the app's layout from the real capture in ../shared (its audio muxed into a .mov by ffmpeg)."""

from __future__ import annotations

import contextlib
import json
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from dataset.ingest import livelink_take as L
from tests.conftest import a2f

LL = "data/livelink-neurosync"
SLATE, SUBJECT = "MySlate", "iPhone"


def _tc(t: float, fps: float = 60.0) -> str:
    """Seconds of day as HH:MM:SS:FF.fff at `fps` (past midnight: the next day's)."""
    whole = int(t)
    return f"{whole // 3600 % 24:02d}:{whole // 60 % 60:02d}:{whole % 60:02d}:{(t - whole) * fps:06.3f}"


def _later(row: str, later_s: int) -> str:
    """A CSV row with its Timecode `later_s` whole seconds later in the day (its frame field as written)."""
    code, rest = row.split(",", 1)
    h, m, sec, ff = code.split(":")
    t = (int(h) * 3600 + int(m) * 60 + int(sec) + later_s) % 86400
    return f"{t // 3600:02d}:{t // 60 % 60:02d}:{t % 60:02d}:{ff},{rest}"


def _mov(path: Path, audio: Path | None, codec: str = "pcm_s16le", audio_at_s: float = 0.0) -> None:
    """A .mov with a tiny video stream (10 fps colour source) and, given one, the wav as its audio track, starting
    `audio_at_s` into the movie."""
    cmd = [L.ffmpeg(), "-hide_banner", "-nostdin", "-v", "error", "-f", "lavfi", "-i", "color=c=gray:s=32x32:r=10"]
    if audio is not None:
        cmd += ["-itsoffset", str(audio_at_s), "-i", str(audio), "-map", "0:v", "-map", "1:a", "-t", "21",
                "-c:a", codec]
    else:
        cmd += ["-t", "2"]
    subprocess.run([*cmd, "-c:v", "mpeg4", "-y", str(path)], check=True, timeout=60)


def make_take(dest: Path, shared: Path, take: int = 7, *, calibrated: bool = False, extra_rows: int = 0,
              audio_late_ms: float = 0.0, startcode_ms: float | None = None, audio: bool = True,
              header: str = "BlendshapeCount", codec: str = "pcm_s16le", audio_at_s: float = 0.0,
              later_s: int = 0) -> Path:
    """A take folder as the app writes it, from the real capture: the audio cut to start `audio_late_ms` after the
    curves' first row, take.json's startTimecode `startcode_ms` after it (default: where the audio starts),
    `frames` `extra_rows` fewer than the CSV's rows, and every timecode `later_s` whole seconds later in the day."""
    folder = dest / f"20261219_{SLATE}_{take}"
    folder.mkdir(parents=True)
    base = f"{SLATE}_{take}_{SUBJECT}"
    lines = (shared / LL / "testset.csv").read_text().splitlines()
    lines[1:] = [_later(line, later_s) for line in lines[1:]]
    lines[0] = lines[0].replace("BlendshapeCount", header)
    body = "\n".join(lines) + "\n"
    if calibrated:
        (folder / f"{base}_cal.csv").write_text(body)
        (folder / f"{base}_raw.csv").write_text(body.replace("0.0", "0.1"))
        (folder / f"{base}_neutral.csv").write_text("\n".join(lines[:6]) + "\n")
    else:
        (folder / f"{base}.csv").write_text(body)
    samples, rate = sf.read(shared / LL / "audio.wav", dtype="int16")
    wav = dest / f"audio{take}.wav"
    sf.write(wav, samples[int(round(audio_late_ms * rate / 1000)):], rate, subtype="PCM_16")
    _mov(folder / f"{base}.mov", wav if audio else None, codec, audio_at_s)
    first = L.seconds(lines[1].split(",")[0], 60.0, "test")
    start = first + (audio_late_ms if startcode_ms is None else startcode_ms) / 1000
    doc = {"version": 1, "slate": SLATE, "take": take, "subject": SUBJECT, "frames": len(lines) - 1 - extra_rows,
           "videoTargetFrameRate": 60, "startTimecode": _tc(start), "endTimecode": lines[-1].split(",")[0],
           "calibrated": calibrated, "deviceModel": "iPhone13,3", "appVersion": "1.4.2"}
    (folder / "take.json").write_text(json.dumps(doc))
    (folder / "frame_log.csv").write_text("".join(f"{i},{_tc(start + i / 60)}\n" for i in range(5)))
    (folder / "video_metadata.json").write_text('{"width": 32, "height": 32}')
    return folder


@pytest.fixture
def ws(tmp_path: Path) -> Path:
    a2f(tmp_path, "init", str(tmp_path / "ws"), "--no-simulator", check=True)
    return tmp_path / "ws"


def test_take_folder_is_added_with_the_apps_records(ws, tmp_path, shared):
    folder = make_take(tmp_path / "day", shared, header="BlendShapeCount")
    proc = a2f(ws, "add-take", "--livelink", str(folder), check=True)
    assert proc.stdout.startswith(f"added raw/{SLATE}/{SLATE}_7 from {folder} (plain CSV, audio +0.0 ms")
    take = ws / "raw" / SLATE / f"{SLATE}_7"
    session = json.loads((take / "session.json").read_text())
    assert session["camera"]["device_model"] == "iPhone13,3" and session["camera"]["app_version"] == "1.4.2"
    assert session["audio"]["placement"].startswith("timecodes: take.json startTimecode")
    record = json.loads((take / "livelink.json").read_text())
    assert (record["slate"], record["take"], record["subject"], record["calibrated"]) == (SLATE, "7", SUBJECT, False)
    assert record["timecodes"]["csv_first"] == "10:13:39:01.936" and record["frames"] == record["csv_rows"] == 1218
    decoded, rate = sf.read(take / "audio.wav", dtype="int16")
    original, _ = sf.read(shared / LL / "audio.wav", dtype="int16")
    assert rate == 44100 and decoded.ndim == 1 and np.array_equal(decoded, original)  # PCM in the .mov: exact


def test_audio_track_starting_late_in_the_mov_is_padded_to_the_movies_start(ws, tmp_path, shared):
    folder = make_take(tmp_path / "day", shared, startcode_ms=-250, codec="aac", audio_at_s=0.25)
    a2f(ws, "add-take", "--livelink", str(folder), check=True)
    take = ws / "raw" / SLATE / f"{SLATE}_7"
    decoded, _ = sf.read(take / "audio.wav", dtype="float32")
    original, _ = sf.read(shared / LL / "audio.wav", dtype="float32")
    assert not decoded[:11000].any()  # the first 250 ms: silence before the track starts
    seg = original[44100:88200]
    lags = [float(np.dot(decoded[44100 + k:88200 + k], seg)) for k in range(11025 - 40, 11025 + 41)]
    assert int(np.argmax(lags)) - 40 == 0  # the AAC track's samples start exactly 11,025 samples in, priming dropped
    assert json.loads((take / "livelink.json").read_text())["audio_offset_s"] == pytest.approx(-0.25, abs=1e-6)


def test_calibrated_take_uses_the_cal_csv(ws, tmp_path, shared):
    folder = make_take(tmp_path / "day", shared, calibrated=True, extra_rows=1)
    proc = a2f(ws, "add-take", "--livelink", str(folder), "--subset", "LL", "--take", "cal1", check=True)
    assert "calibrated CSV" in proc.stdout and "one row more than take.json frames (1217): kept" in proc.stdout
    take = ws / "raw" / "LL" / "cal1"
    assert (take / "solver.csv").read_bytes() == next(folder.glob("*_cal.csv")).read_bytes()
    record = json.loads((take / "livelink.json").read_text())
    assert record["calibrated"] is True and record["csv"] == f"{SLATE}_7_{SUBJECT}_cal.csv"


def test_frame_count_far_from_take_json_is_refused_and_nothing_added(ws, tmp_path, shared):
    folder = make_take(tmp_path / "day", shared, extra_rows=40)
    proc = a2f(ws, "add-take", "--livelink", str(folder))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "1218 rows, but take.json field frames is 1178" in proc.stderr
    assert not (ws / "raw" / SLATE).exists()


def test_take_without_an_audio_track_is_refused_in_one_line(ws, tmp_path, shared):
    folder = make_take(tmp_path / "day", shared, audio=False)
    proc = a2f(ws, "add-take", "--livelink", str(folder))
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"a2f: error: {folder / f'{SLATE}_7_{SUBJECT}.mov'}: no audio track (record with "
                                   f"the app's audio on, or add the take with --solver and --audio)")


def test_a_days_export_comes_in_with_a_zip_and_a_bad_take_refused(ws, tmp_path, shared):
    day = tmp_path / "day"
    make_take(day, shared, take=1)
    make_take(day, shared, take=2, audio=False)
    zipped = make_take(tmp_path / "z", shared, take=3)
    with zipfile.ZipFile(day / "LiveLinkFace_20261219_MySlate_3.zip", "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(zipped.iterdir()):
            zf.write(f, f"{zipped.name}/{f.name}")
    proc = a2f(ws, "add-takes", str(day))
    lines = proc.stdout.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 4
    assert lines[0].startswith(f"added raw/{SLATE}/{SLATE}_1 from ")
    assert lines[1] == f"refused {day / '20261219_MySlate_2'}: {SLATE}_2_{SUBJECT}.mov: no audio track " \
                       f"(record with the app's audio on, or add the take with --solver and --audio)"
    assert lines[2].startswith(f"added raw/{SLATE}/{SLATE}_3 from {day / 'LiveLinkFace_20261219_MySlate_3.zip'}:"
                               f"20261219_MySlate_3/ (plain CSV")
    assert lines[3] == f"add-takes: 2 added, 1 refused, of 3 takes under {day}"
    assert sorted(p.name for p in (ws / "raw" / SLATE).iterdir()) == [f"{SLATE}_1", f"{SLATE}_3"]


def test_timecode_offset_is_placed_and_the_sync_check_confirms_it(ws, tmp_path, shared):
    make_take(tmp_path / "day", shared, take=1, audio_late_ms=300)  # startTimecode says so
    make_take(tmp_path / "day", shared, take=2, audio_late_ms=300, startcode_ms=0)  # timecodes hide it
    a2f(ws, "add-takes", str(tmp_path / "day"), "--subset", "LL", check=True)
    a2f(ws, "run", "align", check=True, timeout=120)
    placed = json.loads((ws / "aligned" / "LL" / f"{SLATE}_1" / "align_report.json").read_text())
    hidden = json.loads((ws / "aligned" / "LL" / f"{SLATE}_2" / "align_report.json").read_text())
    assert placed["audio_first_sample_reported"] - placed["grid_start"] == pytest.approx(0.300, abs=1e-3)
    assert placed["placement"].startswith("timecodes: take.json startTimecode 10:13:39:19.936 (60 fps)")
    # the capture's own pairing sits about -39 ms from the mouth; 300 ms more when the timecodes hide the cut
    assert placed["confidence_z"] > 4 and abs(placed["residual_s"] + 0.039) < 0.015
    assert hidden["confidence_z"] > 4 and hidden["residual_s"] - placed["residual_s"] == pytest.approx(-0.300, abs=0.015)


def test_metahuman_animator_take_is_refused_in_one_line(ws, tmp_path):
    folder = tmp_path / "20261219_MHA_1"
    folder.mkdir()
    (folder / "take.json").write_text('{"slate": "MHA", "take": 1, "frames": 10}')
    (folder / "depth_data.bin").write_bytes(b"\0" * 64)
    _mov(folder / "MHA_1_iPhone.mov", None)
    proc = a2f(ws, "add-take", "--livelink", str(folder))
    assert proc.returncode == 2 and proc.stderr.strip() == (
        f"a2f: error: {folder}: a MetaHuman Animator take (depth data, no blendshape CSV): a2f reads takes recorded "
        f"in the app's Live Link (ARKit) mode")


@pytest.mark.parametrize("member,why", [("../evil.csv", "names a path outside the zip's folder"),
                                        ("/etc/evil.csv", "names a path outside the zip's folder"),
                                        ("t/link.csv", "is a link")])
def test_zip_members_outside_its_folder_or_links_are_refused_before_reading(tmp_path, member, why):
    path = tmp_path / "LiveLinkFace_x.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("t/take.json", "{}")
        info = zipfile.ZipInfo(member)
        if why == "is a link":
            info.external_attr = (0o120777 << 16)
        zf.writestr(info, "/etc/passwd")
    with zipfile.ZipFile(path) as zf, pytest.raises(L.LiveLinkError) as err:
        L.zip_sources(zf, str(path), tmp_path)
    assert str(err.value) == f"{path}: member {member!r} {why}: refused"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["LiveLinkFace_x.zip"]  # nothing extracted


def test_zip_declaring_more_than_the_bound_is_refused_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "LiveLinkFace_big.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("t/take.json", "{}")
        zf.writestr("t/a.mov", b"\0" * 4096)
    monkeypatch.setattr(L, "MAX_ZIP_BYTES", 4000)
    with zipfile.ZipFile(path) as zf, pytest.raises(L.LiveLinkError, match=r"uncompressed, more than"):
        L.zip_sources(zf, str(path), tmp_path)
    monkeypatch.setattr(L, "MAX_ZIP_MEMBERS", 1)
    with zipfile.ZipFile(path) as zf, pytest.raises(L.LiveLinkError, match=r"2 members, more than 1"):
        L.zip_sources(zf, str(path), tmp_path)


def test_csv_choice_prefers_cal_and_never_uses_neutral_or_raw():
    info = L.take_info({"slate": "S", "take": 3}, "take.json", "20261219_S_3")
    names = ["S_3_iPhone_cal.csv", "S_3_iPhone_neutral.csv", "S_3_iPhone_raw.csv", "S_3_iPhone.mov", "frame_log.csv"]
    assert L.choose_files(names, "T", info).csv == "S_3_iPhone_cal.csv"
    assert L.choose_files(["S_3_iPhone.csv", "S_3_iPhone_raw.csv", "S_3_iPhone.mov"], "T", info).csv == "S_3_iPhone.csv"
    with pytest.raises(L.LiveLinkError, match="only S_3_iPhone_neutral.csv, S_3_iPhone_raw.csv: a neutral pose"):
        L.choose_files(["S_3_iPhone_neutral.csv", "S_3_iPhone_raw.csv", "S_3_iPhone.mov"], "T", info)


def test_a_take_across_midnight_comes_in_continuous_and_placed(ws, tmp_path, shared):
    from capture.session import Session
    from dataset.ingest.importer import read_take

    later = 86399 - (10 * 3600 + 13 * 60 + 39)  # the first row at 23:59:59:01.936, the last at 00:00:19
    folder = make_take(tmp_path / "day", shared, take=1, audio_late_ms=1000, later_s=later)
    assert json.loads((folder / "take.json").read_text())["startTimecode"].startswith("00:00:00:01.9")
    a2f(ws, "add-take", "--livelink", str(folder), "--subset", "LL", check=True)
    make_take(tmp_path / "ref", shared, take=2, audio_late_ms=1000)
    a2f(ws, "add-take", "--livelink", str(tmp_path / "ref" / f"20261219_{SLATE}_2"), "--subset", "LL", check=True)
    takes = [ws / "raw" / "LL" / f"{SLATE}_{n}" for n in (1, 2)]
    record = json.loads((takes[0] / "livelink.json").read_text())
    assert record["audio_offset_s"] == pytest.approx(1.0, abs=1e-6)  # startTimecode past midnight, the CSV before
    assert record["timecodes"]["take_end"].startswith("00:00:19:")
    night, day = (read_take(t, Session.read(t))[0] for t in takes)
    t_night, t_day = night.column("time").to_numpy(), day.column("time").to_numpy()
    assert night.num_rows == day.num_rows == 1218
    np.testing.assert_allclose(t_night - t_day, later, atol=1e-6)  # on past midnight: no gap, no step back
    assert night.column("values").to_pylist() == day.column("values").to_pylist()
    assert Session.read(takes[0]).audio.first_sample_time - t_night[0] == pytest.approx(
        Session.read(takes[1]).audio.first_sample_time - t_day[0], abs=1e-6)


def test_audio_timecode_priority_and_midnight():
    info = L.take_info({"slate": "S", "take": 1, "videoTargetFrameRate": 60, "startTimecode": "00:00:00:06"},
                       "take.json", "x")
    mov = L.MovInfo("pcm", "23:59:59:54", 10.0)
    t_csv = L.seconds("23:59:59:50.000", 60.0, "csv")
    placed = L.place(info, "23:59:59:50.000", t_csv, 60.0, mov, None, None, 5.0)
    assert placed.offset_s == pytest.approx(0.9 - 50 / 60)  # the .mov's timecode first, at the CSV's 60 fps
    assert placed.notes == ["take.json startTimecode 00:00:00:06 is +200 ms from .mov timecode 23:59:59:54 (used)"]
    alone = L.place(info, "23:59:59:50.000", t_csv, 60.0, L.MovInfo("pcm", None, None), None, None, 5.0)
    assert alone.offset_s == pytest.approx(1 + 0.1 - 50 / 60)  # across midnight
    with pytest.raises(L.LiveLinkError, match=r"take.json startTimecode 00:00:00:06 is \+0.267 s .* more than"):
        L.place(info, "23:59:59:50.000", t_csv, 60.0, L.MovInfo("pcm", None, None), None, None, 0.1)


def test_a_take_json_rate_other_than_the_csvs_is_refused_in_one_line():
    info = L.take_info({"slate": "S", "take": 1, "videoTargetFrameRate": 30, "startTimecode": "10:00:00:03"},
                       "take.json", "x")
    with pytest.raises(L.LiveLinkError) as err:
        L.place(info, "10:00:00:00.000", 36000.0, 60.0, L.MovInfo("pcm", None, None), None, None, 5.0)
    assert str(err.value) == ("take.json field videoTargetFrameRate: 30 fps, but the CSV's timecodes are read at 60 "
                              "fps (set import.livelink_timecode_fps to the take's rate)")


def _wav(path: Path, seconds: float = 1.0) -> Path:
    t = np.arange(int(44100 * seconds)) / 44100
    sf.write(path, (0.3 * np.sin(2 * np.pi * 220 * t)).astype(np.float32), 44100, subtype="PCM_16")
    return path


def test_a_mov_holding_a_concat_script_is_refused_and_reads_nothing_beside_it(tmp_path):
    _wav(tmp_path / "secret.wav")
    mov = tmp_path / "S_1_iPhone.mov"
    mov.write_text("ffconcat version 1.0\nfile secret.wav\n")
    with pytest.raises(L.LiveLinkError) as err:
        L.probe_mov(mov, "T/S_1_iPhone.mov")
    assert str(err.value).startswith("T/S_1_iPhone.mov: not a readable movie (") and "\n" not in str(err.value)
    with pytest.raises(L.LiveLinkError, match=r"^T/S_1_iPhone.mov: its audio could not be decoded"):
        L.decode_audio(mov, tmp_path / "audio.wav", "T/S_1_iPhone.mov", 1 << 30)
    assert not (tmp_path / "audio.wav").exists()


def test_decoded_audio_carries_no_metadata_chunk(tmp_path):
    mov = tmp_path / "S_1_iPhone.mov"
    _mov(mov, _wav(tmp_path / "a.wav"))
    L.decode_audio(mov, tmp_path / "audio.wav", "T", 1 << 30)
    data = (tmp_path / "audio.wav").read_bytes()
    assert data[:4] == b"RIFF" and data[12:16] == b"fmt " and b"LIST" not in data[:4096]
    assert data[36:40] == b"data"  # fmt (16 bytes) then the samples: no encoder tag, no tags from the .mov


def test_a_link_in_a_take_folder_is_refused_naming_it(tmp_path):
    folder = tmp_path / "20261219_S_1"
    folder.mkdir()
    (folder / "take.json").write_text("{}")
    (tmp_path / "elsewhere.csv").write_text("Timecode\n")
    (folder / "S_1_iPhone.csv").symlink_to(tmp_path / "elsewhere.csv")
    with pytest.raises(L.LiveLinkError) as err:
        L.folder_source(folder, tmp_path)
    assert str(err.value) == f"{folder / 'S_1_iPhone.csv'}: a link: refused (copy the file into the take folder)"


def test_add_takes_refuses_a_linked_export_zip_naming_it(tmp_path):
    (tmp_path / "real.zip").write_bytes(b"")
    (tmp_path / "LiveLinkFace_x.zip").symlink_to(tmp_path / "real.zip")
    assert L.find_takes(tmp_path) == [tmp_path / "LiveLinkFace_x.zip"]
    with contextlib.ExitStack() as stack, pytest.raises(L.LiveLinkError) as err:
        L.open_sources(tmp_path / "LiveLinkFace_x.zip", tmp_path, stack, links=False)
    assert str(err.value) == (f"{tmp_path / 'LiveLinkFace_x.zip'}: a link: refused (add-takes follows no links; "
                              f"name its target)")


def test_add_takes_finding_no_take_fails_saying_how_many_folders_it_skipped(ws, tmp_path, shared):
    day = tmp_path / "day"
    for name in ("20261219_A_1", "20261219_A_2"):  # a CSV and a wav each, no take.json
        (day / name).mkdir(parents=True)
        (day / name / "A_1_iPhone.csv").write_text((shared / LL / "testset.csv").read_text())
        (day / name / "audio.wav").write_bytes((shared / LL / "audio.wav").read_bytes())
    proc = a2f(ws, "add-takes", str(day))
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines() == [f"a2f: error: {day}: no Live Link Face take folders (with take.json) or "
                                        "LiveLinkFace_*.zip exports under it; 2 folders without take.json skipped"]
    assert not (ws / "raw").exists() or not any((ws / "raw").iterdir())


def test_names_with_a_newline_stay_on_their_line(ws, tmp_path):
    day = tmp_path / "day"
    folder = day / "20261219_A\n_1"
    folder.mkdir(parents=True)
    (folder / "take.json").write_text("{}")
    proc = a2f(ws, "add-takes", str(day))
    assert proc.returncode == 1 and proc.stdout.splitlines() == [
        f"refused {day}/20261219_A\\n_1: no blendshape CSV (<Slate>_<Take>_<Subject>.csv) in the take",
        f"add-takes: 0 added, 1 refused, of 1 takes under {day}"]


def test_copies_of_one_export_in_different_folders_give_the_same_records(tmp_path, shared):
    folders = [make_take(tmp_path / "a", shared), make_take(tmp_path / "b" / "deeper", shared)]
    records = []
    for i, folder in enumerate(folders):
        a2f(tmp_path, "init", str(tmp_path / f"ws{i}"), "--no-simulator", check=True)
        a2f(tmp_path / f"ws{i}", "add-take", "--livelink", str(folder), check=True)
        take = tmp_path / f"ws{i}" / "raw" / SLATE / f"{SLATE}_7"
        records.append(((take / "livelink.json").read_bytes(), (take / "session.json").read_bytes()))
    assert records[0] == records[1]
    assert json.loads(records[0][0])["source"] == "20261219_MySlate_7"


def test_take_json_field_of_the_wrong_type_is_named():
    with pytest.raises(L.LiveLinkError, match=r"^take.json: field frames: \"many\" is not a frame count$"):
        L.take_info({"frames": "many"}, "take.json", "x")
    with pytest.raises(L.LiveLinkError, match=r"field startTimecode: '12:00' is not a timecode"):
        L.take_info({"startTimecode": "12:00"}, "take.json", "x")


def test_names_from_slate_are_sanitised():
    assert L.label("My Slate/../x", "s") == "My_Slate_._x" and L.label("...", "s") == "s"


def test_zip_takes_are_found_by_their_take_json_with_dot_parts_dropped(tmp_path):
    path = tmp_path / "LiveLinkFace_two.zip"
    with zipfile.ZipFile(path, "w") as zf:
        for prefix in ("./20261219_A_1/", "20261219_A_2/"):
            zf.writestr(prefix + "take.json", "{}")
            zf.writestr(prefix + "A_iPhone.csv", "Timecode\n")
        zf.writestr("notes.txt", "not a take")
    with zipfile.ZipFile(path) as zf:
        sources = L.zip_sources(zf, str(path), tmp_path)
    assert [(s.shown, s.folder_name, s.names) for s in sources] == [
        (f"{path}:20261219_A_1/", "20261219_A_1", ["A_iPhone.csv", "take.json"]),
        (f"{path}:20261219_A_2/", "20261219_A_2", ["A_iPhone.csv", "take.json"])]


def test_the_csvs_first_timecode_and_frame_field_give_imports_rate(tmp_path):
    from dataset.ingest.importer import read_export

    csv = tmp_path / "S_1_iPhone.csv"
    csv.write_text("Timecode,JawOpen\n10:00:00:28.500,0.1\n10:00:00:29.500,0.1\n10:00:01:00.500,0.1\n")
    first, rate = L._csv_timecodes(csv, 0.0)
    assert (first, rate) == ("10:00:00:28.500", 30.0)  # FF wraps after 29.5: import reads these at 30 fps
    table, _ = read_export(csv)
    assert table.column("time")[0].as_py() == pytest.approx(L.seconds(first, rate, "csv"))


def test_a_25_fps_timecode_csv_is_placed_at_the_rate_import_reads_it_at(shared, tmp_path):
    from dataset.ingest.importer import read_export

    lines = (shared / LL / "testset.csv").read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        code, rest = line.split(",", 1)
        out.append(f"{_tc(L.seconds(code, 60.0, 'csv'), 25.0)},{rest}")
    csv = tmp_path / "S_1_iPhone.csv"
    csv.write_text("\n".join(out) + "\n")
    first, rate = L._csv_timecodes(csv, 0.0)
    table, _ = read_export(csv)
    assert rate == 25.0 and table.column("time")[0].as_py() == pytest.approx(L.seconds(first, rate, "csv"))
