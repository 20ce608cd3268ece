"""The Live Link Face UDP packet, protocol version 6: encode and decode, no I/O.

Layout (network byte order, as Unreal's FNboSerializeToBuffer writes it in the AppleARKitFaceSupport plugin):

    uint8   version (6)
    int32   device id length, then that many UTF-8 bytes
    int32   subject name length, then that many UTF-8 bytes
    int32   frame number          \\
    float32 sub-frame (0 <= s < 1)  > FQualifiedFrameTime
    int32   rate numerator        |
    int32   rate denominator      /
    uint8   blendshape count (61)
    float32 x count, in Unreal's EARFaceBlendShape order (not the app's CSV column order: see CURVES)

Every length is bounded before anything is sliced or allocated; a packet that breaks the layout raises PacketError
with one line saying which field, never anything else.
"""

from __future__ import annotations

import csv
import math
import re
import struct
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

VERSION = 6
COUNT = 61  # EARFaceBlendShape::MAX: 52 ARKit blendshapes, head yaw/pitch/roll, each eye's yaw/pitch/roll
MAX_NAME_BYTES = 256  # device id and subject name (Unreal's receive buffer holds 256 characters for each)
MAX_RATE = 1000  # frames a second a frame time's rate may say
_TIME = struct.Struct(">ifii")  # frame number, sub-frame, rate numerator, rate denominator
_VALUES = struct.Struct(f">B{COUNT}f")
MIN_PACKET = 1 + 4 + 4 + _TIME.size + _VALUES.size
MAX_PACKET = MIN_PACKET + 2 * MAX_NAME_BYTES
CURVES = Path(__file__).parent / "data" / "livelink_order.csv"


class PacketError(ValueError):
    """A datagram that is not a version-6 Live Link Face packet; the message names the field at fault."""

    user_facing = True


@dataclass(frozen=True)
class FaceFrame:
    """One decoded packet: who sent it, its frame time, and the 61 curves in EARFaceBlendShape order."""

    device_id: str
    subject: str
    frame: int
    sub_frame: float
    rate_num: int
    rate_den: int
    values: np.ndarray  # float32, (61,), packet (EARFaceBlendShape) order

    @property
    def rate(self) -> float:
        """Frames a second of the frame time."""
        return self.rate_num / self.rate_den

    def seconds(self) -> float:
        """The frame time in seconds (seconds of day when the app stamps system-clock timecodes)."""
        return (self.frame + self.sub_frame) * self.rate_den / self.rate_num


@lru_cache(maxsize=1)
def _curves() -> tuple[tuple[str, ...], np.ndarray]:
    """Names in EARFaceBlendShape order and, per name, its column in the app's CSV."""
    with open(CURVES, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    rows.sort(key=lambda r: int(r["ear"]))
    names = tuple(r["name"] for r in rows)
    csv_pos = np.array([int(r["csv"]) for r in rows])
    assert [int(r["ear"]) for r in rows] == list(range(COUNT)), f"{CURVES}: ear must run 0..{COUNT - 1}"
    assert sorted(csv_pos) == list(range(COUNT)), f"{CURVES}: csv must be a permutation of 0..{COUNT - 1}"
    return names, csv_pos


def packet_names() -> tuple[str, ...]:
    """The 61 curve names in packet (EARFaceBlendShape) order."""
    return _curves()[0]


def csv_names() -> tuple[str, ...]:
    """The 61 curve names in the app's CSV column order (after Timecode and BlendshapeCount)."""
    names, pos = _curves()
    out = [""] * COUNT
    for name, p in zip(names, pos):
        out[p] = name
    return tuple(out)


def to_csv_order(values: np.ndarray) -> np.ndarray:
    """Curves (..., 61) in packet order rearranged into the CSV's column order."""
    out = np.empty_like(values)
    out[..., _curves()[1]] = values
    return out


def from_csv_order(values: np.ndarray) -> np.ndarray:
    """Curves (..., 61) in the CSV's column order rearranged into packet order."""
    return values[..., _curves()[1]]


def _string(text: str, what: str) -> bytes:
    raw = text.encode("utf-8")
    if len(raw) > MAX_NAME_BYTES:
        raise PacketError(f"{what}: {len(raw)} bytes, over {MAX_NAME_BYTES}")
    return struct.pack(">i", len(raw)) + raw


def encode(frame: FaceFrame) -> bytes:
    """The packet for one frame (checked as decode checks it)."""
    _check_time(frame.frame, frame.sub_frame, frame.rate_num, frame.rate_den)
    values = np.asarray(frame.values, np.float32)
    if values.shape != (COUNT,):
        raise PacketError(f"values: shape {values.shape}, expected ({COUNT},)")
    return (bytes([VERSION]) + _string(frame.device_id, "device id") + _string(frame.subject, "subject name")
            + _TIME.pack(frame.frame, frame.sub_frame, frame.rate_num, frame.rate_den)
            + _VALUES.pack(COUNT, *values.tolist()))


def _check_time(frame: int, sub: float, num: int, den: int) -> None:
    if not -(2**31) <= frame < 2**31:
        raise PacketError(f"frame number {frame}: not an int32")
    if not (math.isfinite(sub) and 0.0 <= sub < 1.0):
        raise PacketError(f"sub-frame {sub!r}: not in [0, 1)")
    if num <= 0 or den <= 0 or num > MAX_RATE * den:
        raise PacketError(f"frame rate {num}/{den}: not a positive rate up to {MAX_RATE} fps")


def _read_string(data: bytes, at: int, what: str) -> tuple[str, int]:
    if at + 4 > len(data):
        raise PacketError(f"{what}: packet ends inside its length ({len(data)} bytes)")
    (n,) = struct.unpack_from(">i", data, at)
    if n < 0 or n > MAX_NAME_BYTES:
        raise PacketError(f"{what}: length {n} is not 0..{MAX_NAME_BYTES}")
    at += 4
    if at + n > len(data):
        raise PacketError(f"{what}: length {n} runs past the packet's end ({len(data)} bytes)")
    try:
        return data[at:at + n].decode("utf-8"), at + n
    except UnicodeDecodeError:
        raise PacketError(f"{what}: not UTF-8") from None


def decode(data: bytes) -> FaceFrame:
    """The frame in one datagram; PacketError naming the field for anything that is not a version-6 face packet."""
    if len(data) < MIN_PACKET or len(data) > MAX_PACKET:
        raise PacketError(f"packet of {len(data)} bytes: a version-{VERSION} face packet has {MIN_PACKET} to {MAX_PACKET}")
    if data[0] != VERSION:
        raise PacketError(f"version {data[0]}: only version {VERSION} is read")
    device, at = _read_string(data, 1, "device id")
    subject, at = _read_string(data, at, "subject name")
    if len(data) - at != _TIME.size + _VALUES.size:
        raise PacketError(f"packet of {len(data)} bytes: {len(data) - at} after the names, expected "
                          f"{_TIME.size + _VALUES.size} (frame time, count, {COUNT} values)")
    frame, sub, num, den = _TIME.unpack_from(data, at)
    _check_time(frame, sub, num, den)
    at += _TIME.size
    if data[at] != COUNT:
        raise PacketError(f"blendshape count {data[at]}: expected {COUNT}")
    values = np.frombuffer(data, ">f4", COUNT, at + 1).astype(np.float32)
    if not np.isfinite(values).all():
        i = int(np.argmax(~np.isfinite(values)))
        raise PacketError(f"curve {packet_names()[i]}: non-finite value {values[i]}")
    return FaceFrame(device, subject, frame, float(sub), num, den, values)


def timecode(frame: int, sub_frame: float, rate_num: int, rate_den: int) -> str:
    """The app's CSV Timecode `HH:MM:SS:FF.fff` for a frame time (FF at the rate rounded to whole frames a second,
    .fff the sub-frame to the millisecond; hours wrap at midnight)."""
    fps = max(1, round(rate_num / rate_den))
    milli = round(sub_frame * 1000)
    if milli >= 1000:
        frame, milli = frame + 1, milli - 1000
    secs, ff = divmod(frame, fps)
    mins, ss = divmod(secs, 60)
    hours, mm = divmod(mins, 60)
    return f"{hours % 24:02d}:{mm:02d}:{ss:02d}:{ff:02d}.{milli:03d}"


def csv_seconds(frame: int, sub_frame: float, rate_num: int, rate_den: int) -> float:
    """The seconds a frame time's CSV Timecode reads back as (HH*3600 + MM*60 + SS + FF.fff / the whole rate, as
    dataset.ingest.importer reads it): the sub-frame to the millisecond, the hours within the day."""
    hh, mm, ss, ff = timecode(frame, sub_frame, rate_num, rate_den).split(":")
    return int(hh) * 3600 + int(mm) * 60 + int(ss) + float(ff) / max(1, round(rate_num / rate_den))


def unwrap_days(seconds: np.ndarray) -> np.ndarray:
    """Seconds of day of a take's rows in order, made to run on across midnight (import reads a CSV's Timecode with
    it, dataset.ingest.importer.parse_timecode): each drop of more than half a day starts the next day."""
    t = np.asarray(seconds, np.float64)
    return t + 86400.0 * np.cumsum(np.r_[0, np.diff(t) < -43200])


_CODE = re.compile(r"^([0-9]{1,2}):([0-9]{2}):([0-9]{2}):([0-9]{1,3})(?:\.([0-9]{1,9}))?$")  # ASCII digits only


def frame_time(code: str, rate_num: int, rate_den: int = 1) -> tuple[int, float]:
    """Frame number and sub-frame of a CSV Timecode `HH:MM:SS:FF.fff` at a rate; PacketError when malformed."""
    match = _CODE.match(code.strip()) if isinstance(code, str) else None
    if not match:
        raise PacketError(f"timecode {code!r}: not HH:MM:SS:FF.fff")
    h, m, s, ff = (int(g) for g in match.groups()[:4])
    sub = float("0." + match.group(5)) if match.group(5) else 0.0  # digits only: 0 <= sub < 1
    fps = max(1, round(rate_num / rate_den))
    if m >= 60 or s >= 60 or ff >= fps:
        raise PacketError(f"timecode {code!r}: not a time of day at {fps} fps")
    return ((h * 60 + m) * 60 + s) * fps + ff, sub
