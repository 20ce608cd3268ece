"""depthai recording and replay: what comes out of a replay is what went into the recording."""

from __future__ import annotations

import time

import numpy as np
import pytest

from capture import rig
from capture.replay import replay_take
from capture.session import Session
from capture.sim.export import write_take
from capture.sim.faults import FaultConfig
from capture.sim.performer import perform
from capture.sim.render import render_depth
from tests.conftest import a2f


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    fixture = tmp_path_factory.mktemp("fixture")
    take = perform("M1", 1, 5.0, seed=2, faults=FaultConfig())
    write_take(take, fixture, video=True)
    out = tmp_path_factory.mktemp("replayed")
    session = replay_take(fixture, out)
    return take, fixture, out, session


def test_replay_gives_identical_frames_sequence_numbers_and_timestamps(recorded):
    take, fixture, out, _ = recorded
    rgb_a, depth_a = rig.read_frames(fixture)
    rgb_b, depth_b = rig.read_frames(out)
    assert [f[0] for f in rgb_b] == [f[0] for f in depth_b] == [int(s) for s in take.frame_seq]
    assert np.allclose([f[1] for f in rgb_b], take.frame_time, atol=1e-6)
    assert all(np.array_equal(a[2], b[2]) for a, b in zip(rgb_a, rgb_b))
    assert all(np.array_equal(a[2], b[2]) for a, b in zip(depth_a, depth_b))


def test_recorded_depth_is_bit_exact(recorded):
    take, fixture, _, _ = recorded
    _, depth = rig.read_frames(fixture)
    assert depth[0][2].dtype == np.uint16
    assert all(np.array_equal(d, render_depth(take.clean[s], take.head[s])) for s, _, d in depth)


def test_replay_counts_drops_from_sequence_gaps(recorded):
    take, _, out, session = recorded
    assert session.counts.dropped_frames == len(take.plan.dropped_frames) > 0
    assert session.counts.frames == len(take.frame_seq)
    assert session.camera["model"].startswith("replay:") and Session.read(out).source == "replay"
    assert (out / "solver.csv").read_bytes() == (recorded[1] / "solver.csv").read_bytes()


def test_capture_device_auto_without_camera_fails_fast(tmp_path):
    t0 = time.monotonic()
    proc = a2f(tmp_path, "capture", "--device", "auto", "--out", str(tmp_path / "take"))
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 1 and "no OAK camera found" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "take").exists()


def test_capture_replay_command_writes_a_session(recorded, tmp_path):
    _, fixture, _, _ = recorded
    out = tmp_path / "take"
    proc = a2f(tmp_path, "capture", "--replay", str(fixture), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert Session.read(out).counts.frames == Session.read(fixture).counts.frames


def test_preview_renders_rgb_depth_curves_with_audio(recorded, tmp_path):
    import subprocess

    import imageio_ffmpeg

    take, _, out, _ = recorded
    video = tmp_path / "take.mp4"
    proc = a2f(tmp_path, "preview", str(out), "-o", str(video))
    assert proc.returncode == 0, proc.stderr
    info = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(video)], capture_output=True, text=True).stderr
    assert "Video: h264" in info and "960x240" in info and "Audio: aac" in info
    import re

    frames = int(re.search(r"wrote .*: (\d+) frames", proc.stdout).group(1))
    assert abs(frames - len(take.clean)) <= 2  # one per frame slot, dropped frames repeated


def test_preview_of_audio_only_take_is_a_clear_error(tmp_path):
    take = perform("F1", 0, 5.0, seed=1, faults=FaultConfig())
    write_take(take, tmp_path)
    proc = a2f(tmp_path, "preview", str(tmp_path), "-o", str(tmp_path / "x.mp4"))
    assert proc.returncode == 2 and "no RGB-D recording" in proc.stderr and not (tmp_path / "x.mp4").exists()


def _records(path):
    from capture import journal

    return sum(1 for _ in journal.read(path.parent.parent, path.stem)) if path.exists() else 0


def test_capture_killed_mid_take_is_recoverable_losing_at_most_the_last_frame(recorded, tmp_path):
    import os
    import signal
    import subprocess
    import sys

    from tests.conftest import REPO

    take, fixture, _, _ = recorded
    out = tmp_path / "take"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "dag.cli", "capture", "--replay", str(fixture), "--out", str(out),
                             "--realtime"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    logs = (out / "journal" / "rgb.bin", out / "journal" / "depth.bin")
    deadline = time.monotonic() + 60
    while not all(log.exists() and _records(log) >= 60 for log in logs):  # both streams past 60 frames
        assert time.monotonic() < deadline and proc.poll() is None, "capture never got going"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert Session.read(out).state == "recording"
    whole = (_records(out / "journal" / "rgb.bin"), _records(out / "journal" / "depth.bin"))
    assert 60 <= min(whole) < len(take.frame_seq)
    done = a2f(tmp_path, "capture", "--recover", str(out))
    assert done.returncode == 0, done.stderr
    session = Session.read(out)
    assert session.state == "recovered" and session.counts.frames == whole[0]
    rgb_fix, depth_fix = rig.read_frames(fixture)
    rgb, depth = rig.read_frames(out, expected=whole[0]), None
    _, depth = rig.read_frames(out, expected=whole[1])
    rgb = rgb[0]
    assert len(rgb) == whole[0] and len(depth) == whole[1]  # every whole journalled frame of each stream
    for got, ref in ((rgb, rgb_fix), (depth, depth_fix)):
        assert [f[0] for f in got] == [f[0] for f in ref[:len(got)]] and [f[1] for f in got] == [f[1] for f in ref[:len(got)]]
        assert all(np.array_equal(a[2], b[2]) for a, b in zip(got, ref))
    assert session.capture_end == pytest.approx(rgb[-1][1] + 1 / 30, abs=1e-5)
    assert not (out / "journal").exists()
    again = a2f(tmp_path, "capture", "--recover", str(out))
    assert again.returncode == 2 and "nothing to recover" in again.stderr


def test_video_paths_outside_the_take_are_refused(recorded, tmp_path):
    import json
    import shutil

    _, fixture, _, _ = recorded
    bad = tmp_path / "bad"
    shutil.copytree(fixture, bad)
    doc = json.loads((bad / "session.json").read_text())
    doc["video"]["rgb"] = "../../etc/passwd"
    (bad / "session.json").write_text(json.dumps(doc))
    proc = a2f(tmp_path, "capture", "--replay", str(bad), "--out", str(tmp_path / "take"))
    assert proc.returncode == 2 and "field video.rgb: '../../etc/passwd' must name a file inside the take folder" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "take").exists()


def test_recover_refuses_a_foreign_wav_without_touching_the_take(recorded, tmp_path):
    import shutil

    import soundfile as sf

    _, _, replayed, _ = recorded
    take = tmp_path / "take"
    shutil.copytree(replayed, take)
    session = Session.read(take)
    session.state = "recording"
    session.write(take)
    sf.write(take / "audio.wav", np.zeros(4800, np.float32), 48000, subtype="FLOAT")  # not the recorder's PCM
    before = {p.name: p.read_bytes() for p in take.iterdir() if p.is_file()}
    proc = a2f(tmp_path, "capture", "--recover", str(take))
    assert proc.returncode == 2 and "audio.wav: not a WAV written by a2f's recorder" in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in take.iterdir() if p.is_file()} == before


def test_recordings_of_the_same_frames_are_the_same_bytes(recorded, tmp_path):
    take, fixture, out, _ = recorded
    again = tmp_path / "fixture"
    again.mkdir()
    write_take(take, again, video=True)  # the same take recorded a second time
    replayed = tmp_path / "replayed"
    replayed.mkdir()
    replay_take(fixture, replayed)
    for first, second in ((fixture, again), (out, replayed)):
        names = sorted(p.name for p in first.iterdir())
        assert names == sorted(p.name for p in second.iterdir()) and "depth.mcap" in names
        assert [n for n in names if (first / n).read_bytes() != (second / n).read_bytes()] == []


def test_a_take_being_captured_is_refused_to_a_second_capture(recorded, tmp_path):
    """Two captures of one take at once: the one that finds the folder held (flock, as a running capture holds it)
    is refused in one line and writes nothing; the take folder stays the first one's."""
    import fcntl
    import os

    _, fixture, _, _ = recorded
    out = tmp_path / "take"
    out.mkdir()
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # the first capture, still writing (nothing in the folder yet)
    try:
        proc = a2f(tmp_path, "capture", "--replay", str(fixture), "--out", str(out))
    finally:
        os.close(fd)
    assert proc.returncode == 3 and "another a2f capture is writing this take" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not any(out.iterdir())
    assert a2f(tmp_path, "capture", "--replay", str(fixture), "--out", str(out)).returncode == 0


def test_a_rig_may_name_channels_with_non_ascii_spaces_but_not_with_control_characters():
    """U+00A0 and U+3000 are spaces in real rigs' names (kept); a newline or U+202E is refused."""
    from capture.rigs import RigError, make

    make("nbsp", ["Jaw\u00a0Open", "Mouth\u3000Close"])
    for bad in ("Jaw\nOpen", "Jaw\u202eOpen"):
        with pytest.raises(RigError, match="control, format and bidi"):
            make("bad", [bad, "MouthClose"])
