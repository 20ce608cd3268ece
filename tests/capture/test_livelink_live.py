"""`a2f capture --livelink` end to end: the real Live Link capture replayed over 127.0.0.1 by pylivelinkface at its
own pace (sped up by a shared clock), host audio from its WAV through the file-backed source, with loss, duplicates,
reordering, a second device and garbage injected; the take imported from the stream equals the CSV imported."""

from __future__ import annotations

import csv
import multiprocessing
import os
import signal
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from capture import journal as J
from capture import livelink_proto as P
from capture.file_audio import FileInputStream, file_rate, scaled_clock
from capture.livelink_live import STREAM, capture_livelink, dropped_frames, recover_livelink
from capture.rigs import builtin
from capture.session import Session
from tests.conftest import a2f

pytest.importorskip("pylivelinkface")  # the dev extra's independent protocol peer

from .livelink_peer import Peer  # noqa: E402

REAL = Path(__file__).resolve().parents[3] / "shared" / "data" / "livelink-neurosync"
needs_real = pytest.mark.skipif(not (REAL / "testset.csv").is_file(), reason="needs ../shared/data/livelink-neurosync")
SPEED = 5.0  # the capture clock runs this many times real time: 20.3 s of capture in about 4 s
OTHER = "0b7e3c52-91aa-4d0e-8f5e-2f4d6c1a9b30"


def _real_frames() -> list[tuple[int, float, np.ndarray]]:
    """(frame number, sub-frame, 61 curves in packet order) of every row of the real capture."""
    with open(REAL / "testset.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))[1:]
    out = []
    for row in rows:
        frame, sub = P.frame_time(row[0], 60)
        out.append((frame, sub, P.from_csv_order(np.array(row[2:], np.float32))))
    return out


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _send(port: int, frames, clock, order: list[int], extra: dict[int, list[bytes]], done: threading.Event,
          c0: float | None = None) -> None:
    """Send frames[i] for i in `order`, each when the clock reaches its frame time after the first's at `c0` (default:
    now), and the datagrams in `extra[i]` right after frame i; then set `done`."""
    peer = Peer()
    t_first = (frames[0][0] + frames[0][1]) / 60
    c0 = clock() if c0 is None else c0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in order:
            frame, sub, values = frames[i]
            due = c0 + (frame + sub) / 60 - t_first  # a late (reordered) frame goes out at once
            while clock() < due:
                time.sleep(0.0005)
            s.sendto(peer.packet(frame, sub, values), ("127.0.0.1", port))
            for data in extra.get(i, []):
                s.sendto(data, ("127.0.0.1", port))
    done.set()


def _capture(tmp: Path, order: list[int], extra: dict[int, list[bytes]] | None = None):
    """Capture the real take sent in `order` into tmp/live; the session and the log lines."""
    frames = _real_frames()
    port, clock, log = _free_port(), scaled_clock(SPEED), []
    audio = FileInputStream(REAL / "audio.wav", clock)
    out = tmp / "live"
    out.mkdir()
    stop, sent = threading.Event(), threading.Event()
    result = {}

    def run():
        result["session"] = capture_livelink(out, "LL", "LL", "live", port=port, bind="127.0.0.1", stop=stop,
                                             clock=clock, open_audio=audio, audio_rate=file_rate(REAL / "audio.wav"),
                                             log=log.append)

    worker = threading.Thread(target=run)
    worker.start()
    for _ in range(200):  # the socket is bound before the audio starts
        if audio.t0 is not None:
            break
        time.sleep(0.01)
    _send(port, frames, clock, order, extra or {}, sent, c0=audio.t0)  # the real take's audio starts at its first row
    audio.done.wait(60)
    stop.set()
    worker.join(60)
    return result["session"], log, frames


def _import_live(folder: Path):
    from dataset.importer import read_take

    return read_take(folder, Session.read(folder))[0]


def _import_csv():
    from dataset.importer import read_export

    return read_export(REAL / "testset.csv", rig=builtin("arkit52"), audio=REAL / "audio.wav")[0]


def _same_rows(live, ref) -> None:
    """`live` holds rows of `ref` (matched by time), their values equal within one float32 step."""
    t_live, t_ref = live.column("time").to_numpy(), ref.column("time").to_numpy()
    at = np.searchsorted(t_ref, t_live)
    assert np.array_equal(t_ref[at], t_live)
    for col in ("values", "head", "tongue"):
        a = np.array(live.column(col).to_pylist(), np.float32)
        b = np.array(ref.column(col).to_pylist(), np.float32)[at]
        np.testing.assert_array_max_ulp(a, b, maxulp=1)
    assert live.column("mask").to_pylist() == [ref.column("mask").to_pylist()[i] for i in at]


@needs_real
def test_live_stream_imports_as_the_csv_does(tmp_path) -> None:
    session, log, frames = _capture(tmp_path, list(range(1218)))
    c = session.counts
    assert (c.frames, c.dropped_frames, c.duplicated_packets, c.reordered_packets, c.refused_packets,
            c.undecodable_packets) == (1218, 0, 0, 0, 0, 0)
    assert (session.source, session.rig, session.fps, session.state) == ("livelink", "arkit52", 60.0, "complete")
    assert session.camera["serial"] == "6f1f6b5e-0d4e-11f0-9cd2-0242ac120002" and session.camera["subject"] == "iPhone"
    assert not (tmp_path / "live" / "journal").exists()
    live, ref = _import_live(tmp_path / "live"), _import_csv()
    assert live.num_rows == ref.num_rows == 1218
    _same_rows(live, ref)


@needs_real
def test_loss_duplicates_reordering_and_a_second_device_are_counted(tmp_path) -> None:
    order = [i for i in range(1218) if i not in (100, 101, 500, 900)]  # 4 frames lost
    for i in (300, 800):  # two pairs arrive swapped
        a = order.index(i)
        order[a], order[a + 1] = order[a + 1], order[a]
    order[order.index(200) + 1:order.index(200) + 1] = [200]  # two sent twice
    order[order.index(700) + 1:order.index(700) + 1] = [700]
    other = Peer(subject="iPad", device=OTHER)
    values = np.zeros(P.COUNT, np.float32)
    extra = {400: [other.packet(1, 0.0, values), b"not a face packet"], 401: [other.packet(2, 0.0, values)],
             402: [bytes([6]) + (2**31 - 1).to_bytes(4, "big") + b"\0" * 300]}
    session, log, frames = _capture(tmp_path, order, extra)
    c = session.counts
    assert (c.frames, c.dropped_frames, c.duplicated_packets, c.reordered_packets, c.refused_packets,
            c.undecodable_packets) == (1214, 4, 2, 2, 2, 2)
    assert sum("refusing device" in line for line in log) == 1
    assert sum("not Live Link Face packets" in line for line in log) == 1
    live, ref = _import_live(tmp_path / "live"), _import_csv()
    assert live.num_rows == 1214
    _same_rows(live, ref)  # in frame-time order, the reordered pairs in place


def _child(out: str, port: int, t0: float) -> None:
    clock = scaled_clock(SPEED, t0)
    capture_livelink(Path(out), "LL", "LL", "live", port=port, bind="127.0.0.1", clock=clock,
                     open_audio=FileInputStream(REAL / "audio.wav", clock), audio_rate=file_rate(REAL / "audio.wav"),
                     log=lambda line: None)


@needs_real
def test_a_killed_capture_recovers_from_its_journal(tmp_path) -> None:
    frames = _real_frames()
    out, port, t0 = tmp_path / "live", _free_port(), time.monotonic()
    out.mkdir()
    child = multiprocessing.get_context("fork").Process(target=_child, args=(str(out), port, t0))
    child.start()
    try:
        time.sleep(0.3)
        _send(port, frames[:600], scaled_clock(SPEED, t0), list(range(600)), {}, threading.Event())
        journal = out / J.JOURNAL_DIR / f"{STREAM}.bin"
        for _ in range(400):  # until the child has journalled all 600 (no timing is asserted)
            if journal.is_file() and sum(1 for _ in J.read_packets(out, STREAM, P.MAX_PACKET)) == 600:
                break
            time.sleep(0.05)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.join()
    assert Session.read(out).state == "recording"
    proc = a2f(tmp_path, "capture", "--recover", str(out))
    assert proc.returncode == 0 and proc.stdout.startswith(f"recovered {out}: 600 frames"), proc.stderr
    session = Session.read(out)
    assert (session.state, session.counts.frames, session.counts.dropped_frames) == ("recovered", 600, 0)
    assert not (out / J.JOURNAL_DIR).exists()
    live = _import_live(out)
    assert live.num_rows == 600
    _same_rows(live, _import_csv())


def test_dropped_frames_counts_time_gaps_at_the_streams_step() -> None:
    assert dropped_frames(np.array([10, 11, 12, 15, 16, 16, 18])) == 3
    assert dropped_frames(np.array([0, 2, 4, 8, 10])) == 1  # a 30 fps stream numbered at 60
    assert dropped_frames(np.array([40.998, 42.000, 43.002, 45.006])) == 1  # the real app's numbers skip 41: not lost
    assert dropped_frames(np.array([5.0])) == 0


def test_recover_refuses_a_finished_livelink_take(tmp_path) -> None:
    Session("t", "LL", "LL", "", "full", rig="arkit52", source="livelink", state="complete").write(tmp_path)
    with pytest.raises(Exception, match="state: 'complete': nothing to recover"):
        recover_livelink(tmp_path)


def test_cli_capture_without_a_stream_leaves_no_take(tmp_path) -> None:
    port = _free_port()
    proc = a2f(tmp_path, "capture", "--livelink", "--subset", "LL", "--take", "t1", "--seconds", "0.3",
               "--bind", "127.0.0.1", "--port", str(port), timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) >= 1 and lines[-1].startswith("a2f: error: ")
    assert "PortAudio" in lines[-1] or "input device" in lines[-1] or "no Live Link Face frame arrived" in lines[-1]
    assert not (tmp_path / "raw" / "LL" / "t1").exists()


def test_cli_capture_refuses_a_bad_port(tmp_path) -> None:
    proc = a2f(tmp_path, "capture", "--livelink", "--subset", "LL", "--take", "t1", "--port", "70000")
    assert proc.returncode == 2 and proc.stderr.strip() == "a2f: error: --port 70000: not a UDP port (1-65535)"
    assert not (tmp_path / "raw").exists()
