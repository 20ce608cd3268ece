"""`a2f capture --livelink` end to end: the real Live Link capture replayed over 127.0.0.1 at its own pace (sped up by
a shared clock) as the app's packets (capture.livelink_proto.encode, which test_livelink_proto checks against
pylivelinkface both ways), host audio from its WAV through the file-backed source, with loss, duplicates, reordering,
a second device and garbage injected; the take imported from the stream equals the CSV imported."""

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
from capture.livelink_live import STREAM, _Loop, capture_livelink, clock_shift, finish, recover_livelink
from capture.livelink_track import dropped_frames
from capture.rigs import builtin
from capture.session import Session, SessionError
from tests.conftest import a2f

REAL = Path(__file__).resolve().parents[3] / "shared" / "data" / "livelink-neurosync"
needs_real = pytest.mark.skipif(not (REAL / "testset.csv").is_file(), reason="needs ../shared/data/livelink-neurosync")
SPEED = 5.0  # the capture clock runs this many times real time: 20.3 s of capture in about 4 s
DEVICE = "6f1f6b5e-0d4e-11f0-9cd2-0242ac120002"
OTHER = "0b7e3c52-91aa-4d0e-8f5e-2f4d6c1a9b30"


def _packet(frame: int, sub: float, values: np.ndarray, device: str = DEVICE, subject: str = "iPhone",
            rate: tuple[int, int] = (60, 1)) -> bytes:
    """The app's packet for one frame."""
    return P.encode(P.FaceFrame(device, subject, frame, sub, rate[0], rate[1], values))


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


DAY = 86400 * 60  # frames of a day at 60 fps: the frame number wraps to 0 at midnight


def _queued(port: int) -> int:
    """Bytes of datagrams waiting in the socket bound to 127.0.0.1:port (Linux's /proc/net/udp; 0 elsewhere)."""
    try:
        with open("/proc/net/udp", encoding="ascii") as fh:
            rows = [line.split() for line in fh.readlines()[1:]]
    except OSError:
        return 0
    return next((int(r[4].split(":")[1], 16) for r in rows if r[1] == f"0100007F:{port:04X}"), 0)


def _send(port: int, frames, clock, order: list[int], extra: dict[int, list[bytes]], done: threading.Event,
          c0: float | None = None) -> None:
    """Send frames[i] for i in `order`, each when the clock reaches its frame time after the first's at `c0` (default:
    now), and the datagrams in `extra[i]` right after frame i (`extra[-1]` before the first), waiting while the
    receiver's queue holds over 1 MB (so that the kernel drops nothing); then set `done`. Frame numbers run on past
    midnight in `frames` and wrap to 0 in the packets, as the app's timecode does."""
    t_first = (frames[0][0] + frames[0][1]) / 60
    c0 = clock() if c0 is None else c0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for data in extra.get(-1, []):
            s.sendto(data, ("127.0.0.1", port))
        for i in order:
            frame, sub, values = frames[i]
            due = c0 + (frame + sub) / 60 - t_first  # a late (reordered) frame goes out at once
            while clock() < due:
                time.sleep(0.0005)
            s.sendto(_packet(frame % DAY, sub, values), ("127.0.0.1", port))
            for data in extra.get(i, []):
                s.sendto(data, ("127.0.0.1", port))
            while i in extra and _queued(port) > 1 << 20:
                time.sleep(0.001)
    done.set()


def _capture(tmp: Path, order: list[int], extra: dict[int, list[bytes]] | None = None, frames=None,
             whole_audio: bool = True, speed: float = SPEED, name: str = "live", span: list | None = None, **kw):
    """Capture the real take (or `frames`) sent in `order` into tmp/NAME; the session, the log lines and the frames
    (and in `span`, the seconds the capture's clock ran). The capture stops when the audio file has played (or,
    without `whole_audio`, once everything was sent)."""
    frames = _real_frames() if frames is None else frames
    port, clock, log = _free_port(), scaled_clock(speed), []
    audio = FileInputStream(REAL / "audio.wav", clock)
    out = tmp / name
    out.mkdir()
    stop, sent = threading.Event(), threading.Event()
    result = {}

    def run():
        try:
            result["session"] = capture_livelink(out, "LL", "LL", "live", port=port, bind="127.0.0.1", stop=stop,
                                                 clock=clock, open_audio=audio,
                                                 audio_rate=file_rate(REAL / "audio.wav"), log=log.append, **kw)
        except Exception as exc:  # noqa: BLE001 - handed to the test
            result["error"] = exc

    worker = threading.Thread(target=run)
    t0 = clock()
    worker.start()
    for _ in range(200):  # the socket is bound before the audio starts
        if audio.t0 is not None:
            break
        time.sleep(0.01)
    _send(port, frames, clock, order, extra or {}, sent, c0=audio.t0)  # the real take's audio starts at its first row
    if whole_audio:
        audio.done.wait(60)
    stop.set()
    worker.join(60)
    if span is not None:
        span.append(clock() - t0)
    if "error" in result:
        raise result["error"]
    return result["session"], log, frames


def _import_live(folder: Path):
    from dataset.ingest.importer import read_take

    return read_take(folder, Session.read(folder))[0]


def _import_csv():
    from dataset.ingest.importer import read_export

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
    assert session.camera["serial"] == DEVICE and session.camera["subject"] == "iPhone"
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
    values = np.zeros(P.COUNT, np.float32)
    extra = {400: [_packet(1, 0.0, values, OTHER, "iPad"), b"not a face packet"],
             401: [_packet(2, 0.0, values, OTHER, "iPad")],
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
        for _ in range(1000):  # session.json is written once the socket is bound
            if (out / "session.json").is_file() or not child.is_alive():
                break
            time.sleep(0.01)
        assert (out / "session.json").is_file()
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
    with pytest.raises(SessionError, match="state: 'complete': nothing to recover"):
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


def _loop(folder: Path) -> tuple[_Loop, list[str]]:
    log: list[str] = []
    return _Loop(J.Journal(folder), time.monotonic, log.append), log


def test_rates_other_than_30_or_60_are_refused_and_named_once(tmp_path) -> None:
    loop, log = _loop(tmp_path)
    values = np.zeros(P.COUNT, np.float32)
    for i in range(3):
        loop.packet(_packet(100 + i, 0.0, values, rate=(60000, 1001)), 1.0 + i)
    loop.packet(_packet(200, 0.0, values, rate=(25, 1)), 5.0)
    loop.packet(_packet(300, 0.0, values), 6.0)
    loop.packet(_packet(301, 0.0, values), 6.1)
    loop.journal.close()
    c = loop.tracker.counts
    assert (c.frames, c.refused) == (2, 4) and loop.tracker.rate == (60, 1)
    assert log == [f"livelink: refusing device '{DEVICE}' ('iPhone') at {rate} fps: a2f captures the stream at 30 or "
                   f"60 fps (set the app's frame rate to 30 or 60)" for rate in ("60000/1001", "25/1")]


def test_a_take_of_other_rates_only_is_refused_naming_them(tmp_path) -> None:
    loop, _ = _loop(tmp_path)
    for i in range(3):
        loop.packet(_packet(100 + i, 0.0, np.zeros(P.COUNT, np.float32), rate=(60000, 1001)), 1.0 + i)
    loop.journal.close()
    session = Session("t", "LL", "LL", "", "full", rig="arkit52", source="livelink", state="recording")
    with pytest.raises(SessionError) as err:
        finish(tmp_path, session)
    assert str(err.value) == (f"{tmp_path}: no Live Link Face frame at 30 or 60 fps arrived (3 packets at 60000/1001 "
                              f"fps refused): set the app's frame rate to 30 or 60")


def test_one_frame_stamped_in_the_future_does_not_move_the_take() -> None:
    times = 36000 + np.arange(600) / 60
    delay = 0.004 + 0.002 * np.random.default_rng(0).random(600)  # a LAN's 4-6 ms
    arrival = times + delay
    arrival[300] = times[300] - 3.0  # one frame stamped 3 s ahead of the rest
    assert clock_shift(arrival, times) == pytest.approx(0.004, abs=0.0002)  # the least-delayed packets, not -3 s


def test_the_shift_uses_the_times_the_csv_reads_back_as(tmp_path) -> None:
    from dataset.ingest.importer import parse_timecode

    frames = [(2209141, 0.9364), (2209170, 0.0004), (2209171, 0.9996)]
    codes = np.array([P.timecode(f, s, 60, 1) for f, s in frames], dtype=object)
    back = parse_timecode(codes, 0.0, tmp_path / "solver.csv")
    assert [P.csv_seconds(f, s, 60, 1) for f, s in frames] == pytest.approx(back.tolist(), abs=1e-9)
    assert back[0] == pytest.approx(36819 + 1.936 / 60, abs=1e-9)  # the sub-frame to the millisecond, as written
