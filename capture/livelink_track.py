"""Which Live Link Face packets become a take's frames, with every structure bounded against a hostile sender; no I/O.

The tracker keeps one device's stream (the first seen, or the one `--device` / `--subject` asks for) at 30 or 60
fps, each frame time once. Frame numbers are timecodes (frames since midnight at the stream's rate): each is
unwrapped to the day nearest the latest kept frame, so a take runs on across midnight. The other devices, subjects
and rates it refuses are named up to MAX_OTHERS and only counted after that. The same tracker decides live and at
`--recover` (from the journal, which holds every packet whose decision a replay must see again).
"""

from __future__ import annotations

import dataclasses
import struct
from dataclasses import dataclass

import numpy as np

from dag.errors import show

from . import livelink_proto as P

RATES = (30, 60)  # frames a second the app's stream is captured at (import reads Live Link timecodes at 30 or 60)
MAX_OTHERS = 16  # other (device, subject, rate)s named in the log, session.json and errors; the rest only counted
SHOWN_OTHERS = 4  # of them, named in a one-line error
JOURNALLED = ("kept", "reordered", "refused-filter", "refused-rate", "refused-new")  # decisions a replay must see
Other = tuple[str, str, int, int]  # device id, subject, rate numerator, rate denominator


@dataclass
class StreamCounts:
    """What a stream's packets were."""

    frames: int = 0
    duplicated: int = 0
    reordered: int = 0
    refused: int = 0
    undecodable: int = 0
    unlisted: int = 0  # of the refused: packets of others past the MAX_OTHERS named


@dataclass
class Tally:
    """Packets the journal does not hold (their decision needs no replay), counted; one fixed-size record."""

    refused: int = 0
    unlisted: int = 0
    duplicated: int = 0
    undecodable: int = 0

    _FORMAT = struct.Struct(">4q")
    SIZE = _FORMAT.size

    def pack(self) -> bytes:
        """The record's bytes."""
        return self._FORMAT.pack(self.refused, self.unlisted, self.duplicated, self.undecodable)

    @classmethod
    def unpack(cls, data: bytes) -> "Tally":
        """The tally in a record (all zero for a record of another size)."""
        if len(data) != cls.SIZE:
            return cls()
        return cls(*cls._FORMAT.unpack(data))

    def count(self, decision: str) -> None:
        """Count one packet the journal does not hold, by the tracker's decision (or 'undecodable')."""
        if decision == "undecodable":
            self.undecodable += 1
        elif decision == "duplicate":
            self.duplicated += 1
        else:
            self.refused += 1
            self.unlisted += decision == "refused-unlisted"


def supported_rate(num: int, den: int) -> bool:
    """Whether a stream's rate is one the CSV's timecodes carry exactly: 30 or 60 whole frames a second."""
    return den > 0 and num % den == 0 and num // den in RATES


def unwrap(frame: int, day: int, near: int | None) -> int:
    """A timecode's frame number (frames since midnight, `day` of them a day) on the day nearest frame `near`
    (unwrapped): past midnight it wraps to 0, so a drop of more than half a day is the next day."""
    if near is None:
        return frame
    return frame + day * round((near - frame) / day)


def describe(other: Other) -> str:
    """'DEVICE' ('SUBJECT', NUM/DEN fps), names shown escaped."""
    device, subject, num, den = other
    return f"{show(device)} ({show(subject)}, {num}/{den} fps)"


class Tracker:
    """Which packets become frames: the wanted (else the first) device's at 30 or 60 fps, each frame time once, in
    frame-time order across midnight."""

    def __init__(self, device: str | None = None, subject: str | None = None) -> None:
        self.want = (device, subject)
        self.device: str | None = None
        self.subject = ""
        self.rate = (0, 1)
        self.frames: dict[tuple[int, float], tuple[float, P.FaceFrame]] = {}
        self.latest: tuple[int, float] | None = None
        self.counts = StreamCounts()
        self.others: dict[Other, None] = {}  # insertion-ordered, at most MAX_OTHERS

    def wants(self, device: str, subject: str) -> bool:
        """Whether packets from this device and subject are the ones asked for (any, for what was not asked)."""
        want_device, want_subject = self.want
        return want_device in (None, device) and want_subject in (None, subject)

    def _refuse(self, frame: P.FaceFrame, why: str) -> str:
        self.counts.refused += 1
        other = (frame.device_id, frame.subject, frame.rate_num, frame.rate_den)
        if other in self.others:
            return "refused"
        if len(self.others) >= MAX_OTHERS:
            self.counts.unlisted += 1
            return "refused-unlisted"
        self.others[other] = None
        return why

    def offer(self, ts: float, frame: P.FaceFrame) -> str:
        """Decide one decoded packet: 'kept', 'reordered' (kept, earlier than one before), 'duplicate', or refused:
        'refused-filter' / 'refused-rate' / 'refused-new' (the first of an other not asked for, at a rate other than
        30 or 60 fps before any is kept, of another device or rate than the one kept), 'refused' (an other named
        before) or 'refused-unlisted' (past MAX_OTHERS)."""
        if not self.wants(frame.device_id, frame.subject):
            return self._refuse(frame, "refused-filter")
        if self.device is None and not supported_rate(frame.rate_num, frame.rate_den):
            return self._refuse(frame, "refused-rate")
        if self.device is None:
            self.device, self.subject, self.rate = frame.device_id, frame.subject, (frame.rate_num, frame.rate_den)
        if (frame.device_id, frame.rate_num, frame.rate_den) != (self.device, *self.rate):
            return self._refuse(frame, "refused-new")
        day = 86400 * self.rate[0] // self.rate[1]
        number = unwrap(frame.frame, day, None if self.latest is None else self.latest[0])
        key = (number, frame.sub_frame)
        if key in self.frames:
            self.counts.duplicated += 1
            return "duplicate"
        self.frames[key] = (ts, frame if number == frame.frame else dataclasses.replace(frame, frame=number))
        self.counts.frames += 1
        if self.latest is not None and key < self.latest:
            self.counts.reordered += 1
            return "reordered"
        self.latest = key
        return "kept"

    def ordered(self) -> list[tuple[float, P.FaceFrame]]:
        """(arrival time, frame) of the kept frames in frame-time order (frame numbers unwrapped past midnight)."""
        return [self.frames[k] for k in sorted(self.frames)]

    def dropped(self) -> int:
        """Frames missing between the first and the last kept one."""
        return dropped_frames(np.array([frame + sub for frame, sub in self.frames]))

    def seen(self) -> str:
        """The others refused, named up to SHOWN_OTHERS, for a one-line message."""
        names = [describe(o) for o in list(self.others)[:SHOWN_OTHERS]]
        more = len(self.others) - len(names)
        if more or self.counts.unlisted:
            names.append(f"{more} more" + (f" and {self.counts.unlisted} packets of devices not listed"
                                           if self.counts.unlisted else ""))
        return ", ".join(names) or "nothing"


def dropped_frames(times: np.ndarray) -> int:
    """Frames missing from a stream, from its frame times (frame number plus sub-frame): each gap counted in the
    stream's usual steps. By time, not by frame number: ARKit's frames drift against the timecode's rate, so the
    real app's numbers skip one now and then (40.998 -> 42.000) with nothing lost."""
    unique = np.unique(times)
    if len(unique) < 2:
        return 0
    step = np.diff(unique)
    usual = float(np.median(step))
    return int(np.maximum(np.round(step / usual) - 1, 0).sum())
