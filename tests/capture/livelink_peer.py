"""The independent protocol peer for the tests: pylivelinkface (PyPI, MIT) building packets with frame times of our choosing.

pylivelinkface stamps every packet with the time of day it reads from datetime.now() (at its hard-coded 60 fps) and
sends a fixed sub-frame; here its clock is set per packet to the time the frame carries, so the packets are its own
encoding of the frames given.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import struct
from unittest import mock

import numpy as np

import pylivelinkface.pylivelinkface as plf_mod
from pylivelinkface import FaceBlendShape, PyLiveLinkFace

FPS = 60  # pylivelinkface's frame numbers are 60 fps time of day


def _clock_for(frame: int) -> _dt.datetime:
    """A time of day at which pylivelinkface's Timecode(60, ...) gives `frame` (its frames are 1-based, counting the
    fraction of the millisecond field it formats)."""
    secs, ff = divmod(frame, FPS)
    k = ff - 1
    if k < 0:
        secs, k = secs - 1, FPS - 1
    micro = round(k * 1000 / FPS)  # its fraction of a millisecond, times 60, is k
    hours, rest = divmod(secs, 3600)
    return _dt.datetime(2024, 12, 4, hours % 24, rest // 60, rest % 60, micro)


class _Clock:
    def __init__(self) -> None:
        self.now_value = _dt.datetime(2024, 12, 4)

    @property
    def datetime(self):  # the module attribute pylivelinkface calls: datetime.datetime.now()
        clock = self

        class _DT(_dt.datetime):
            @classmethod
            def now(cls, tz=None):
                return clock.now_value

        return _DT


class Peer:
    """A pylivelinkface sender of chosen frames: `packet(frame, sub_frame, values)` with values in packet order."""

    def __init__(self, subject: str = "iPhone", device: str = "6f1f6b5e-0d4e-11f0-9cd2-0242ac120002") -> None:
        self.clock = _Clock()
        with self._patched():
            self.face = PyLiveLinkFace(name=subject, uuid=device, fps=FPS, filter_size=5)

    @contextlib.contextmanager
    def _patched(self):
        with mock.patch.object(plf_mod, "datetime", self.clock):
            yield

    def packet(self, frame: int, sub_frame: float, values: np.ndarray) -> bytes:
        """The library's packet for one frame (no smoothing: no_filter=True)."""
        for shape in FaceBlendShape:
            self.face.set_blendshape(shape, float(values[shape.value]), no_filter=True)
        self.face._sub_frame = struct.unpack(">I", struct.pack(">f", sub_frame))[0]  # it sends this word as is
        self.clock.now_value = _clock_for(frame)
        with self._patched():
            return self.face.encode()


def decode(data: bytes):
    """pylivelinkface's reading of a packet: (found, PyLiveLinkFace)."""
    return PyLiveLinkFace.decode(data)
