"""The Live Link Face packet codec (capture/livelink_proto.py) against pylivelinkface, its curve-order table, and
hostile packets."""

from __future__ import annotations

import csv
import datetime
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from capture import livelink_proto as P
from capture.rigs import DATA

pytest.importorskip("pylivelinkface")  # the dev extra's independent protocol peer

from .livelink_peer import Peer  # noqa: E402
from .livelink_peer import decode as peer_decode  # noqa: E402

REAL = Path(__file__).resolve().parents[3] / "shared" / "data" / "livelink-neurosync" / "testset.csv"
DEVICE = "6f1f6b5e-0d4e-11f0-9cd2-0242ac120002"


def _frame(frame: int = 2209141, sub: float = 0.936) -> P.FaceFrame:
    values = np.linspace(-1, 1, P.COUNT).astype(np.float32)
    return P.FaceFrame(DEVICE, "iPhone", frame, float(np.float32(sub)), 60, 1, values)


def _second_of_day(t: datetime.datetime) -> int:
    return t.hour * 3600 + t.minute * 60 + t.second


def test_decode_reads_pylivelinkface_packets() -> None:
    values = np.random.default_rng(0).random(P.COUNT).astype(np.float32)
    peer = Peer(subject="iPhone", device=DEVICE)
    for _ in range(5):
        before = datetime.datetime.now()
        packet = peer.packet(values)
        after = datetime.datetime.now()
        got = P.decode(packet)
        assert (got.device_id, got.subject, got.rate_num, got.rate_den) == (DEVICE, "iPhone", 60, 1)
        assert np.array_equal(got.values, values)
        assert got.frame == peer_decode(packet)[1]._frames  # the library's own reading of the same frame number
        # its clock: the frame's whole seconds are the time of day (its frame within the second comes from the
        # milliseconds it formats into Timecode's frame field, so only the seconds are compared). Timecode reads a
        # few of those strings (e.g. "0.997", "333.998") as 60 or 61 frames, a carry into the next second's frame 0
        # or 1: about 3 % of the milliseconds, and the reason this check once failed in CI.
        carried = got.frame % 60 <= 1 and got.frame // 60 == _second_of_day(after) + 1
        assert _second_of_day(before) <= got.frame // 60 <= _second_of_day(after) or carried
        assert 0 <= got.sub_frame < 1


def test_pylivelinkface_reads_our_packets() -> None:
    frame = _frame()
    found, face = peer_decode(P.encode(frame))
    assert found
    assert (face.uuid, face.name, face._frames, face.fps, face._denominator) == ("$" + DEVICE, "iPhone", 2209141, 60, 1)
    assert face._sub_frame == pytest.approx(0.936, abs=1e-7)
    assert np.array_equal(np.asarray(face._blend_shapes, np.float32), frame.values)


def test_encode_decode_round_trip_is_exact() -> None:
    frame = _frame(frame=-5, sub=0.0)
    back = P.decode(P.encode(frame))
    assert (back.device_id, back.subject, back.frame, back.sub_frame) == (DEVICE, "iPhone", -5, 0.0)
    assert np.array_equal(back.values, frame.values)
    assert len(P.encode(frame)) == P.MIN_PACKET + len(DEVICE) + len("iPhone")


def test_packet_order_is_unreals_enum_and_pylivelinkfaces() -> None:
    from pylivelinkface import FaceBlendShape

    assert P.packet_names() == tuple(m.name for m in sorted(FaceBlendShape, key=lambda m: m.value))


def test_csv_order_swaps_exactly_jaw_and_mouth_left_right() -> None:
    arkit = [r["name"] for r in csv.DictReader(open(DATA / "arkit52.csv", encoding="utf-8"))]
    angles = ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw",
              "RightEyePitch", "RightEyeRoll"]
    assert list(P.csv_names()) == arkit + angles
    moved = sorted(n for i, n in enumerate(P.packet_names()) if P.csv_names()[i] != n)
    assert moved == ["JawLeft", "JawRight", "MouthLeft", "MouthRight"]
    v = np.arange(P.COUNT, dtype=np.float32)
    assert P.to_csv_order(v)[P.csv_names().index("JawLeft")] == P.packet_names().index("JawLeft")
    assert np.array_equal(P.from_csv_order(P.to_csv_order(v)), v)


@pytest.mark.skipif(not REAL.is_file(), reason="needs ../shared/data/livelink-neurosync")
def test_csv_order_is_the_real_exports_header() -> None:
    header = next(csv.reader(open(REAL, encoding="utf-8")))
    assert tuple(header[2:]) == P.csv_names()


def test_timecode_is_the_apps_text_and_reads_back() -> None:
    assert P.timecode(2209141, float(np.float32(0.936)), 60, 1) == "10:13:39:01.936"
    assert P.timecode(2209199, 0.9996, 60, 1) == "10:13:40:00.000"  # the sub-frame rounds into the next frame
    assert P.frame_time("10:13:39:01.936", 60) == (2209141, 0.936)


@pytest.mark.parametrize("bad, field", [
    (lambda b: bytes([5]) + b[1:], "version 5"),
    (lambda b: b[:1] + struct.pack(">i", 2**31 - 1) + b[5:], "device id: length 2147483647"),
    (lambda b: b[:1] + struct.pack(">i", -1) + b[5:], "device id: length -1"),
    (lambda b: b[:1] + struct.pack(">i", 0) + b[5:], "subject name: length 912666982 is not 0..256"),
    (lambda b: b[:-P.COUNT * 4 - 1] + bytes([52]) + b[-P.COUNT * 4:], "blendshape count 52"),
    (lambda b: b[:-4] + struct.pack(">f", float("nan")), "curve RightEyeRoll: non-finite"),
    (lambda b: b + b"\0", "262 after the names, expected 261"),
    (lambda b: b[:10], "packet of 10 bytes"),
    (lambda b: b * 4, "packet of"),
])
def test_hostile_packets_are_one_line_errors(bad, field) -> None:
    with pytest.raises(P.PacketError) as err:
        P.decode(bad(P.encode(_frame())))
    assert field in str(err.value) and "\n" not in str(err.value)


def test_bad_frame_time_is_refused() -> None:
    packet = bytearray(P.encode(_frame()))
    at = 1 + 4 + len(DEVICE) + 4 + len("iPhone")
    packet[at + 4:at + 8] = struct.pack(">f", 1.5)
    with pytest.raises(P.PacketError, match=r"sub-frame 1.5: not in \[0, 1\)"):
        P.decode(bytes(packet))
    packet[at + 4:at + 16] = struct.pack(">fii", 0.5, 0, 1)
    with pytest.raises(P.PacketError, match="frame rate 0/1"):
        P.decode(bytes(packet))


@pytest.mark.parametrize("code", ["10:13:39:01.5e3", "10:13:39:0_1.936", "10:13:39:+1.936", "10:13:39:01.-5",
                                  "10:13:39:01.inf", "10:13:39:01.", "-1:13:39:01.000", "10:13:39:\u0661.000"])
def test_frame_time_takes_digits_only(code) -> None:
    with pytest.raises(P.PacketError, match=r"not HH:MM:SS:FF.fff$"):
        P.frame_time(code, 60)


def _mutated(data: st.DataObject) -> bytes:
    base = bytearray(P.encode(_frame()))
    for _ in range(data.draw(st.integers(0, 6))):
        at = data.draw(st.integers(0, len(base) - 1))
        base[at] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(base)))
    return bytes(base[:cut]) + data.draw(st.binary(max_size=8))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_decode_gives_a_frame_or_a_packet_error(data) -> None:
    raw = data.draw(st.binary(max_size=1200))
    for packet in (raw, _mutated(data)):
        try:
            frame = P.decode(packet)
        except P.PacketError as exc:
            assert str(exc) and "\n" not in str(exc)
        else:
            assert frame.values.shape == (P.COUNT,) and np.isfinite(frame.values).all()
            assert 0 <= frame.sub_frame < 1 and frame.rate_num > 0 and frame.rate_den > 0
