"""The independent protocol peer for the tests: pylivelinkface (PyPI, MIT) building packets through its public API.

pylivelinkface stamps every packet with the time of day it reads from its own clock (datetime.now(), at its
hard-coded 60 fps) and a fixed sub-frame word; the tests compare what they can choose (values, subject, device) and
the frame steps its clock produces, never patching it.
"""

from __future__ import annotations

import numpy as np

from pylivelinkface import FaceBlendShape, PyLiveLinkFace

FPS = 60  # pylivelinkface's frame numbers are 60 fps time of day


class Peer:
    """A pylivelinkface sender: `packet(values)` with values in packet order, stamped by the library's clock."""

    def __init__(self, subject: str = "iPhone", device: str = "6f1f6b5e-0d4e-11f0-9cd2-0242ac120002") -> None:
        self.face = PyLiveLinkFace(name=subject, uuid=device, fps=FPS, filter_size=5)

    def packet(self, values: np.ndarray) -> bytes:
        """The library's packet for one frame of `values` (no smoothing: no_filter=True), at its clock's time."""
        for shape in FaceBlendShape:
            self.face.set_blendshape(shape, float(values[shape.value]), no_filter=True)
        return self.face.encode()


def decode(data: bytes):
    """pylivelinkface's reading of a packet: (found, PyLiveLinkFace)."""
    return PyLiveLinkFace.decode(data)
