"""depthai v3 host pipelines: a stream checker shared by live capture, fixture recording and replay.

Live capture puts `Camera` + `StereoDepth` in front of the checker; the simulator puts a mock camera
(a ThreadedHostNode sending rendered frames) there; replay puts depthai's own ReplayVideo /
ReplayMessage there. Behind the checker, RecordVideo (lossless .avi + .mcap metadata, RGB) and
RecordMessage (.mcap, RAW16 depth) write the take, keeping sequence numbers and timestamps.
"""

from __future__ import annotations

import contextlib
import datetime
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from .recording import settle_recordings

RGB_VIDEO, RGB_META, DEPTH_FILE = "rgb.avi", "rgb.mcap", "depth.mcap"


def _dai():
    import depthai as dai

    return dai


@dataclass
class StreamStats:
    """What the checker saw on one stream."""

    frames: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (after seq, missing count)
    first_ts: float | None = None
    last_ts: float | None = None

    def see(self, seq: int, ts: float, step: int = 1) -> None:
        """Account one message."""
        if self.last_seq is not None and seq - self.last_seq > step:
            self.gaps.append((self.last_seq, (seq - self.last_seq) // step - 1))
        if self.first_seq is None:
            self.first_seq, self.first_ts = seq, ts
        self.last_seq, self.last_ts = seq, ts
        self.frames += 1

    @property
    def dropped(self) -> int:
        """Frames missing from the sequence numbers."""
        return sum(n for _, n in self.gaps)

    @property
    def fps(self) -> float:
        """Measured frame rate over the stream."""
        if self.frames < 2 or self.last_ts == self.first_ts:
            return 0.0
        return (self.last_seq - self.first_seq) / (self.last_ts - self.first_ts)


def make_checker_class():
    """The checker node class (built lazily so importing this module does not import depthai)."""
    dai = _dai()

    class StreamChecker(dai.node.ThreadedHostNode):
        """Passes RGB and depth through to the recorders, counting frames and sequence gaps."""

        def __init__(self) -> None:
            super().__init__()
            self.rgb_in = self.createInput()
            self.depth_in = self.createInput()
            self.rgb_out = self.createOutput()
            self.depth_out = self.createOutput()
            self.stats = {"rgb": StreamStats(), "depth": StreamStats()}
            self.last_message = time.monotonic()
            self.on_frame: Callable[[str, int, float], None] | None = None
            self.wrapped: set[str] = set()  # streams whose looping replay came round again
            self.limit: int | None = None  # frames per stream that make up the take
            self.journal = None  # a capture.journal.Journal when the take must survive a crash

        def run(self) -> None:
            while self.isRunning():
                got = False
                for name, inp, out in (("rgb", self.rgb_in, self.rgb_out), ("depth", self.depth_in, self.depth_out)):
                    msg = inp.tryGet()
                    if msg is None:
                        continue
                    got = True
                    seq, ts = msg.getSequenceNum(), msg.getTimestamp().total_seconds()
                    last = self.stats[name].last_seq
                    full = self.limit is not None and self.stats[name].frames >= self.limit
                    if name in self.wrapped or full or (last is not None and seq <= last):
                        self.wrapped.add(name)  # a second pass of a looping replay: not part of the take
                        continue
                    self.stats[name].see(seq, ts)
                    if self.journal is not None:
                        self.journal.append(name, seq, ts, msg.getCvFrame() if name == "rgb" else msg.getFrame())
                    out.send(msg)
                    if self.on_frame:
                        self.on_frame(name, msg.getSequenceNum(), ts)
                if got:
                    self.last_message = time.monotonic()
                else:
                    time.sleep(0.001)

    return StreamChecker


def make_mock_camera_class():
    """A mock camera node replaying rendered frames at their capture timestamps."""
    dai = _dai()

    class MockCamera(dai.node.ThreadedHostNode):
        """Sends (seq, timestamp, rgb, depth) tuples from a generator as ImgFrames; sets `done` at the end."""

        def __init__(self) -> None:
            super().__init__()
            self.rgb = self.createOutput()
            self.depth = self.createOutput()
            self.frames: Iterator[tuple[int, float, np.ndarray, np.ndarray]] = iter(())
            self.done = threading.Event()
            self.period = 0.0  # seconds between frames; 0 sends as fast as the pipeline takes them

        def run(self) -> None:
            try:
                for seq, ts, rgb, depth in self.frames:  # either image may be None: that stream skips the frame
                    if self.period:
                        time.sleep(self.period)
                    stamp = datetime.timedelta(seconds=float(ts))
                    if rgb is not None:
                        img = dai.ImgFrame()
                        img.setCvFrame(rgb, dai.ImgFrame.Type.BGR888i)
                        img.setSequenceNum(int(seq))
                        img.setTimestamp(stamp)
                        img.setTimestampDevice(stamp)
                        self.rgb.send(img)
                    if depth is not None:
                        d = dai.ImgFrame()
                        d.setFrame(depth)
                        d.setType(dai.ImgFrame.Type.RAW16)
                        d.setWidth(depth.shape[1])
                        d.setHeight(depth.shape[0])
                        d.setSequenceNum(int(seq))
                        d.setTimestamp(stamp)
                        d.setTimestampDevice(stamp)
                        self.depth.send(d)
                    if not self.isRunning():
                        break
            finally:
                self.done.set()

    return MockCamera


REPLAY_SPEED = 10.0  # replay nodes pace by fps; timestamps still come from the recording's metadata


def _recorders(pipeline, checker, folder: Path, fps: float, streams: tuple[str, ...] = ("rgb", "depth")):
    dai = _dai()
    if "rgb" in streams:
        rv = pipeline.create(dai.node.RecordVideo)
        rv.setRecordVideoFile(folder / RGB_VIDEO)
        rv.setRecordMetadataFile(folder / RGB_META)
        rv.setFps(int(round(fps)))  # without it RecordVideo drops its first frames to estimate the rate
        checker.rgb_out.link(rv.input)
    if "depth" in streams:
        rm = pipeline.create(dai.node.RecordMessage)
        rm.setRecordFile(folder / DEPTH_FILE)
        checker.depth_out.link(rm.input)


def _drain(pipeline, checker, expected: int | None, finished: Callable[[], bool], streams: tuple[str, ...],
           idle_s: float = 1.0, timeout_s: float = 3600) -> None:
    """Run until `expected` frames per stream arrived, or the source finished and the checker went idle."""
    start = time.monotonic()
    while pipeline.isRunning():
        counts = [checker.stats[s].frames for s in streams]
        if expected is not None and min(counts) >= expected:
            time.sleep(0.2)  # let the recorders write the last frames
            break
        if finished() and time.monotonic() - checker.last_message > idle_s:
            break
        if time.monotonic() - start > timeout_s:
            raise TimeoutError("depthai pipeline did not finish in time")
        time.sleep(0.01)


def record_frames(folder: Path, frames: Iterator[tuple[int, float, np.ndarray | None, np.ndarray | None]],
                  n_frames: int | None, fps: float, speed: float | None = None) -> dict[str, StreamStats]:
    """Record rendered frames through the mock camera, checker and depthai recorders into `folder`."""
    dai = _dai()
    with dai.Pipeline(False) as pipeline:
        cam = pipeline.create(make_mock_camera_class())
        cam.frames = frames
        cam.period = 1 / (fps * speed) if speed else 0.0
        checker = pipeline.create(make_checker_class())
        cam.rgb.link(checker.rgb_in)
        cam.depth.link(checker.depth_in)
        _recorders(pipeline, checker, folder, fps)
        pipeline.start()
        _drain(pipeline, checker, n_frames, cam.done.is_set, ("rgb", "depth"))
        pipeline.stop()
    settle_recordings(folder, fps, (RGB_META, DEPTH_FILE))  # known frames: the same bytes every time
    return checker.stats


def _replay_node(pipeline, fixture: Path, stream: str, fps: float, loop: bool = False):
    dai = _dai()
    if stream == "rgb":
        node = pipeline.create(dai.node.ReplayVideo)
        node.setReplayVideoFile(fixture / RGB_VIDEO)
        node.setReplayMetadataFile(fixture / RGB_META)
        node.setOutFrameType(dai.ImgFrame.Type.BGR888i)
    else:
        node = pipeline.create(dai.node.ReplayMessage)
        node.setReplayFile(fixture / DEPTH_FILE)
    node.setLoop(loop)
    node.setFps(fps * REPLAY_SPEED)
    return node


def replay(fixture: Path, folder: Path, fps: float, expected: int | None = None,
           on_frame: Callable[[str, int, float], None] | None = None, journal=None) -> dict[str, StreamStats]:
    """Replay a fixture's RGB-D recording through the checker into new recordings under `folder`.

    depthai stops a whole pipeline when a non-looping replay node ends, dropping frames still queued
    behind it. So each stream replays in its own pipeline, looping, and the checker passes on exactly
    the `expected` frames of the first pass (session.json's frame count). Without a count, the replay
    runs once and may lose the last frames under load.
    """
    dai = _dai()
    stats: dict[str, StreamStats] = {}
    with contextlib.ExitStack() as stack:
        running = []
        for stream in ("rgb", "depth"):  # both streams at once, as a camera delivers them
            pipeline = stack.enter_context(dai.Pipeline(False))
            node = _replay_node(pipeline, fixture, stream, fps, loop=expected is not None)
            checker = pipeline.create(make_checker_class())
            checker.on_frame = on_frame
            checker.limit = expected
            checker.journal = journal
            node.out.link(checker.rgb_in if stream == "rgb" else checker.depth_in)
            _recorders(pipeline, checker, folder, fps, (stream,))
            running.append((stream, pipeline, node, checker))
        for _, pipeline, _, _ in running:
            pipeline.start()
        for stream, pipeline, node, checker in running:
            _drain(pipeline, checker, expected, lambda: stream in checker.wrapped or not node.isRunning(), (stream,))
        time.sleep(0.3)  # the recorders write what the checkers have passed on
        for stream, pipeline, _, checker in running:
            pipeline.stop()
            stats[stream] = checker.stats[stream]
    settle_recordings(folder, fps, (RGB_META, DEPTH_FILE))  # a replay's frames are known: the same bytes every time
    return stats


def read_frames(folder: Path, fps: float = 30.0, expected: int | None = None
                ) -> tuple[list[tuple[int, float, np.ndarray]], list[tuple[int, float, np.ndarray]]]:
    """All RGB and depth frames of a recorded take as (seq, timestamp, array), read with depthai's replay nodes.

    The frame count comes from the folder's session.json when not given; with a count the replay loops
    and stops after it (see `replay` for why), without one it runs once at recorded speed.
    """
    dai = _dai()
    if expected is None and (folder / "session.json").is_file():
        from .session import Session

        expected = Session.read(folder).counts.frames
    out = []
    for stream in ("rgb", "depth"):
        got: list[tuple[int, float, np.ndarray]] = []
        with dai.Pipeline(False) as pipeline:
            node = _replay_node(pipeline, folder, stream, fps if expected else fps / REPLAY_SPEED, loop=expected is not None)
            queue = node.out.createOutputQueue(maxSize=64, blocking=True)
            pipeline.start()
            try:
                while expected is None or len(got) < expected:
                    msg = queue.get()
                    arr = msg.getCvFrame() if stream == "rgb" else msg.getFrame()
                    got.append((msg.getSequenceNum(), msg.getTimestamp().total_seconds(), np.array(arr, copy=True)))
            except dai.MessageQueue.QueueException:
                pass  # the queue closes when a single-pass replay ends
            pipeline.stop()
        out.append(got)
    return out[0], out[1]


def find_device_or_fail(timeout_s: float = 2.0) -> object:
    """The first attached OAK camera's info, or a one-line error at once (depthai itself waits ~12 s)."""
    dai = _dai()
    deadline = time.monotonic() + timeout_s
    while True:
        devices = dai.Device.getAllAvailableDevices()
        if devices:
            return devices[0]
        if time.monotonic() > deadline:
            raise RuntimeError("no OAK camera found (depthai lists no available devices: check USB/PoE connection); "
                               "use --replay FIXTURE_DIR to run without a camera")
        time.sleep(0.2)
