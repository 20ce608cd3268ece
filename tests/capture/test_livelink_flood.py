"""`a2f capture --livelink` against a hostile sender: the real stream over 127.0.0.1 under a flood of packets from
random device ids, the real device at another rate, its frames sent again, garbage and giant datagrams, 100 for each
real frame; the device and subject filter; the journal's ceiling; and a replay of the journal deciding every packet
as the live run did."""

from __future__ import annotations

import re

import numpy as np
import pytest

from capture import journal as J
from capture import livelink_proto as P
from capture.livelink_live import TALLY, TALLY_S, JournalFull, NoFrames, _Loop, finish, replay
from capture.livelink_track import MAX_OTHERS, SHOWN_OTHERS, Tally
from capture.session import Session

from .test_livelink_live import DAY, DEVICE, OTHER, _capture, _packet, _real_frames, needs_real

FRAMES = 480  # 8 s of the real take
RECORD = J._HEAD.size  # bytes of a journal record's header
FLOOD_PACKET = len(_packet(0, 0.0, np.zeros(P.COUNT, np.float32), "x" * 36, "s" * 8))


def _random_devices(n: int, rng: np.random.Generator) -> list[bytes]:
    """`n` version-6 packets at 60 fps, each from its own random 36-character device id (subject 's' * 8, random frame
    number)."""
    template = np.frombuffer(_packet(0, 0.0, np.zeros(P.COUNT, np.float32), "x" * 36, "s" * 8), np.uint8)
    out = np.tile(template, (n, 1))
    out[:, 5:41] = rng.choice(np.frombuffer(b"0123456789abcdef", np.uint8), (n, 36))
    out[:, 54:57] = rng.integers(0, 256, (n, 3), dtype=np.uint8)  # the frame number's low bytes (under a day's)
    return [row.tobytes() for row in out]


def _flood(frames, rng: np.random.Generator) -> tuple[dict[int, list[bytes]], dict[str, int]]:
    """100 datagrams before the first frame and after each (91 random devices, the real device at 25 fps, 5 of the
    frame again, 3 garbage; a 60 kB datagram after every 10th) in a random order (the first, the 25 fps one), and
    how many of each were sent."""
    devices = iter(_random_devices(91 * (len(frames) + 1), rng))
    extra, sent = {}, {"devices": 0, "rate": 0, "again": 0, "garbage": 0}
    for i in range(-1, len(frames)):
        burst = [next(devices) for _ in range(91)]
        burst.append(_packet(1000 + i, 0.0, np.zeros(P.COUNT, np.float32), rate=(25, 1)))
        if i >= 0:
            frame, sub, values = frames[i]
            burst += [_packet(frame, sub, values)] * 5
        garbage = [bytes([7]) + rng.bytes(int(rng.integers(0, 400))) for _ in range(3)]
        burst += garbage + ([rng.bytes(60000)] if i % 10 == 0 else [])
        order = rng.permutation(len(burst) - 1) if i < 0 else rng.permutation(len(burst))
        extra[i] = [burst[91]] + [(burst[:91] + burst[92:])[k] for k in order] if i < 0 else [burst[k] for k in order]
        sent["devices"] += 91
        sent["rate"] += 1
        sent["again"] += 5 if i >= 0 else 0
        sent["garbage"] += len(garbage) + (i % 10 == 0)
    return extra, sent


def _journal_line(log: list[str]) -> dict[str, int]:
    line = next(x for x in log if x.startswith("livelink: journal "))
    m = re.match(r"livelink: journal ([\d,]+) bytes \((\d+) frames, (\d+) other devices' first packets, (\d+) tallies\)",
                 line)
    assert m, line
    return dict(zip(("bytes", "frames", "others", "tallies"), (int(g.replace(",", "")) for g in m.groups())))


@needs_real
def test_a_flood_of_random_devices_leaves_the_take_and_a_bounded_journal(tmp_path) -> None:
    frames = _real_frames()[:FRAMES]
    calm, calm_log, _ = _capture(tmp_path, list(range(FRAMES)), frames=frames, whole_audio=False, name="calm")
    extra, sent = _flood(frames, np.random.default_rng(22))
    span: list[float] = []
    session, log, _ = _capture(tmp_path, list(range(FRAMES)), extra, frames=frames, whole_audio=False, name="flood",
                               span=span, device=DEVICE)
    assert (tmp_path / "flood" / "solver.csv").read_bytes() == (tmp_path / "calm" / "solver.csv").read_bytes()
    c = session.counts
    assert (c.frames, c.dropped_frames, c.reordered_packets) == (FRAMES, 0, 0)
    assert (c.refused_packets, c.duplicated_packets, c.undecodable_packets) == (
        sent["devices"] + sent["rate"], sent["again"], sent["garbage"])
    assert session.camera["only_device"] == DEVICE and session.camera["only_subject"] is None
    assert session.camera["refused_unlisted"] == sent["devices"] - (MAX_OTHERS - 1)  # the 25 fps stream is named
    assert len(session.camera["refused_streams"]) == MAX_OTHERS
    real = len(_packet(*frames[0]))
    quiet, loud = _journal_line(calm_log), _journal_line(log)
    assert quiet == {"bytes": FRAMES * (RECORD + real), "frames": FRAMES, "others": 0, "tallies": 0}
    assert (loud["frames"], loud["others"]) == (FRAMES, MAX_OTHERS)
    # the frames, the first packet of each named other (one at 25 fps, the rest the flood's) and the tallies
    assert loud["bytes"] == (quiet["bytes"] + RECORD + real + (MAX_OTHERS - 1) * (RECORD + FLOOD_PACKET)
                             + loud["tallies"] * (RECORD + 32))
    assert loud["tallies"] <= span[0] / TALLY_S + 2  # one each TALLY_S of the capture's clock at most, one at the stop
    assert sum("refusing device" in line for line in log) == MAX_OTHERS
    assert sum(f"over {MAX_OTHERS} other devices" in line for line in log) == 1


def _journalled(tmp_path, packets: list[bytes], **kw) -> tuple[_Loop, list[str]]:
    """The packets through a receive loop into tmp_path's journal (arriving 1/60 s apart), its final tally written."""
    log: list[str] = []
    loop = _Loop(J.Journal(tmp_path), lambda: 0.0, log.append, **kw)
    for i, data in enumerate(packets):
        loop.packet(data, 100.0 + i / 60)
    loop.idle(100.0 + len(packets) / 60, force=True)
    loop.journal.close()
    return loop, log


def _mixed(rng: np.random.Generator) -> list[bytes]:
    """The real take's first 300 frames, numbered across midnight, from two devices with what a hostile network
    does: frames sent twice and swapped, other devices and subjects, garbage."""
    frames = _real_frames()[:300]
    out = []
    for i, (frame, sub, values) in enumerate(frames):
        frame = (frame - frames[0][0] + DAY - 150) % DAY  # midnight at the 150th frame
        out.append(_packet(frame, sub, values))
        out.append(_packet(frame, sub, values, OTHER, "iPad"))
        if i % 7 == 0:
            out.append(_packet(frame, sub, values))
        if i % 11 == 0:
            out.append(_packet(frame, sub, values, subject="iPhone 2"))
        if i % 13 == 0:
            out += _random_devices(3, rng) + [rng.bytes(int(rng.integers(0, 500)))]
    for a in range(40, 280, 60):
        out[a], out[a + 1] = out[a + 1], out[a]
    return out


@needs_real
@pytest.mark.parametrize("want", [{}, {"device": OTHER}, {"subject": "iPhone 2"}, {"device": DEVICE, "subject": "iPhone"}])
def test_the_journal_replays_every_decision_of_the_live_run(tmp_path, want) -> None:
    loop, _ = _journalled(tmp_path, _mixed(np.random.default_rng(1)), **want)
    live = loop.tracker
    session = Session("t", "LL", "LL", "", "full", rig="arkit52", source="livelink", state="recording",
                      camera={"only_device": want.get("device"), "only_subject": want.get("subject")})
    again = replay(tmp_path, session)
    assert again.counts == live.counts and again.counts.frames > 0
    assert list(again.others) == list(live.others)
    assert [(ts, f.frame, f.sub_frame, f.values.tobytes()) for ts, f in again.ordered()] == [
        (ts, f.frame, f.sub_frame, f.values.tobytes()) for ts, f in live.ordered()]
    assert again.device == want.get("device", DEVICE)
    numbers = [f.frame for _, f in again.ordered()]
    assert numbers[0] < DAY <= numbers[-1] and np.all(np.diff(numbers) > 0)  # on across midnight


def test_a_flood_of_other_devices_journals_only_the_first_named(tmp_path) -> None:
    packets = _random_devices(10_000, np.random.default_rng(2))
    loop, log = _journalled(tmp_path, packets, device=DEVICE, max_bytes=64 << 10)  # the flood alone: 3.9 MB
    c = loop.tracker.counts
    assert (c.frames, c.refused, c.unlisted) == (0, 10_000, 10_000 - MAX_OTHERS)
    assert [seq for seq, _, _ in J.read_packets(tmp_path, "livelink", P.MAX_PACKET)] == list(range(MAX_OTHERS))
    assert loop.bytes == MAX_OTHERS * (RECORD + FLOOD_PACKET) + loop.tallies * (RECORD + 32)
    assert loop.tallies <= 2 + 10_000 / 60 / TALLY_S  # the first, one each TALLY_S of arrival time, the last
    assert len(log) == MAX_OTHERS + 1


def test_a_filter_that_never_matches_names_what_was_asked_and_seen(tmp_path) -> None:
    packets = _random_devices(50, np.random.default_rng(3))
    _journalled(tmp_path, packets, device="6f1f6b5e", subject="iPhone")
    session = Session("t", "LL", "LL", "", "full", rig="arkit52", source="livelink", state="recording",
                      camera={"listen": "127.0.0.1:11111", "only_device": "6f1f6b5e", "only_subject": "iPhone"})
    with pytest.raises(NoFrames) as err:
        finish(tmp_path, session)
    message = str(err.value)
    assert "\n" not in message and message.startswith(
        f"{tmp_path}: no Live Link Face frame from device '6f1f6b5e' and subject 'iPhone' arrived on 127.0.0.1:11111 "
        f"(50 packets refused, from '")
    assert message.count("('ssssssss', 60/1 fps)") == SHOWN_OTHERS
    assert message.endswith(f", {MAX_OTHERS - SHOWN_OTHERS} more and {50 - MAX_OTHERS} packets of devices not "
                            f"listed): check --device / --subject")


def test_the_journal_ceiling_stops_the_capture_in_one_line_and_the_take_recovers(tmp_path) -> None:
    values = np.zeros(P.COUNT, np.float32)
    packets = [_packet(5000 + i, 0.0, values) for i in range(20)]
    size = RECORD + len(packets[0])
    log: list[str] = []
    loop = _Loop(J.Journal(tmp_path), lambda: 0.0, log.append, max_bytes=10 * size)
    with pytest.raises(JournalFull) as err:
        for i, data in enumerate(packets):
            loop.packet(data, 1.0 + i / 60)
    loop.journal.close()
    assert str(err.value) == (f"{tmp_path / 'journal'}: the take's journal reached its ceiling of {10 * size:,} bytes "
                              f"(livelink_live.MAX_JOURNAL_BYTES): capture stopped")
    assert (tmp_path / "journal" / "livelink.bin").stat().st_size == 10 * size
    again = replay(tmp_path, Session("t", "LL", "LL", "", "full", rig="arkit52", source="livelink", state="recording"))
    assert [f.frame for _, f in again.ordered()] == list(range(5000, 5010))


def test_tallies_are_written_only_when_the_counts_change(tmp_path) -> None:
    values = np.zeros(P.COUNT, np.float32)
    packets = [_packet(5000 + i, 0.0, values) for i in range(600)] + [_packet(5000, 0.0, values)] * 3
    loop, _ = _journalled(tmp_path, packets)
    tallies = [Tally.unpack(raw) for _, _, raw in J.read_packets(tmp_path, TALLY, 32)]
    assert loop.tallies == len(tallies) == 2  # the first duplicate's, then the stop's
    assert [t.duplicated for t in tallies] == [1, 3] and loop.tracker.counts.duplicated == 3


def test_cli_capture_refuses_subject_without_livelink_and_no_source(tmp_path) -> None:
    from tests.conftest import a2f

    proc = a2f(tmp_path, "capture", "--replay", str(tmp_path), "--subject", "iPhone", "--out", str(tmp_path / "t"))
    assert (proc.returncode, proc.stderr.strip()) == (
        2, "a2f: error: --subject: only with --livelink (the Live Link subject name to record)")
    proc = a2f(tmp_path, "capture", "--out", str(tmp_path / "t"))
    assert (proc.returncode, proc.stderr.strip()) == (
        2, "a2f: error: one of --device, --livelink, --replay or --recover is required")
