"""Live capture from the Live Link Face app (`a2f capture --livelink`): its UDP stream and host audio stamped on one
clock, into a raw take folder that `import` reads as any Live Link Face take.

Every decoded packet is journalled as it arrives (its bytes and its arrival time on the host clock); the take's
files are built from the journal alone, at a clean stop and by `a2f capture --recover` after a kill alike. The
curves are written as the app's own CSV (`solver.csv`: Timecode, BlendshapeCount, the 61 curves in its column
order) with the timecodes the packets carry; session.json's `solver_time_shift_s` puts them on the host clock,
the one audio.wav's stamps (audio_clock.csv) are on: a low percentile of the packets' arrival minus the time their
CSV Timecode reads back as (`clock_shift`). Only streams at 30 or 60 fps are captured: the CSV's timecodes label
frames at the whole rate, and import reads them at 30 or 60.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from dag import durable
from dag.errors import show

from . import journal as J
from . import livelink_proto as P
from .live import AUDIO_RATE, _audio_stream
from .session import AudioInfo, Counts, Session, SessionError

DEFAULT_PORT = 11111  # the app's default Live Link target port
SOURCE = "livelink"  # session.json `source` of a take captured from the app's stream
MODEL = "Live Link Face"
STREAM = "livelink"  # the journal's stream name
SOLVER = "solver.csv"
RCVBUF = 4 << 20  # bytes of datagrams the kernel may queue while the loop writes (about 5,000 packets)
PROGRESS_S = 2.0  # seconds between progress lines
RATES = (30, 60)  # frames a second the app's stream is captured at (import reads Live Link timecodes at 30 or 60)
SHIFT_WINDOW_S = 1.0  # frames whose delay is further than this from the median delay are not the clock's
SHIFT_PERCENTILE = 2.0  # the clock: this low percentile of the delays (the least-delayed packets, one outlier aside)


@dataclass
class StreamCounts:
    """What a stream's packets were."""

    frames: int = 0
    duplicated: int = 0
    reordered: int = 0
    refused: int = 0
    undecodable: int = 0


class Tracker:
    """Which packets become frames: the first device's at 30 or 60 fps, each frame time once, in frame-time order."""

    def __init__(self) -> None:
        self.device: str | None = None
        self.subject = ""
        self.rate = (0, 1)
        self.frames: dict[tuple[int, float], tuple[float, P.FaceFrame]] = {}
        self.latest: tuple[int, float] | None = None
        self.counts = StreamCounts()
        self.others: set[tuple[str, int, int]] = set()

    def offer(self, ts: float, frame: P.FaceFrame) -> str:
        """Count one decoded packet: 'kept', 'reordered' (kept, earlier than one before), 'duplicate', 'refused'
        (another device or rate), 'refused-new' (the first packet of that other device or rate) or 'refused-rate'
        (the first packet at a rate other than 30 or 60 fps, before any is kept)."""
        other = (frame.device_id, frame.rate_num, frame.rate_den)
        if self.device is None and not supported_rate(frame.rate_num, frame.rate_den):
            self.counts.refused += 1
            new = other not in self.others
            self.others.add(other)
            return "refused-rate" if new else "refused"
        if self.device is None:
            self.device, self.subject, self.rate = frame.device_id, frame.subject, (frame.rate_num, frame.rate_den)
        if other != (self.device, *self.rate):
            self.counts.refused += 1
            new = other not in self.others
            self.others.add(other)
            return "refused-new" if new else "refused"
        key = (frame.frame, frame.sub_frame)
        if key in self.frames:
            self.counts.duplicated += 1
            return "duplicate"
        self.frames[key] = (ts, frame)
        self.counts.frames += 1
        if self.latest is not None and key < self.latest:
            self.counts.reordered += 1
            return "reordered"
        self.latest = key
        return "kept"

    def ordered(self) -> list[tuple[float, P.FaceFrame]]:
        """(arrival time, frame) of the kept frames in frame-time order."""
        return [self.frames[k] for k in sorted(self.frames)]

    def dropped(self) -> int:
        """Frames missing between the first and the last kept one."""
        return dropped_frames(np.array([frame + sub for frame, sub in self.frames]))


def supported_rate(num: int, den: int) -> bool:
    """Whether a stream's rate is one the CSV's timecodes carry exactly: 30 or 60 whole frames a second."""
    return den > 0 and num % den == 0 and num // den in RATES


def clock_shift(arrival: np.ndarray, times: np.ndarray) -> float:
    """The host clock minus the frames' clock: a low percentile of the delays (arrival - frame time) among those
    within SHIFT_WINDOW_S of the median, so that no single frame stamped in the future moves the take."""
    delay = np.asarray(arrival, np.float64) - np.asarray(times, np.float64)
    near = delay[np.abs(delay - np.median(delay)) <= SHIFT_WINDOW_S]
    return float(np.percentile(near, SHIFT_PERCENTILE))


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


def open_socket(bind: str, port: int) -> socket.socket:
    """A UDP socket listening on bind:port; RuntimeError in one line when it cannot."""
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
        sock.bind((bind, port))
    except (OSError, OverflowError) as exc:
        sock.close()
        raise RuntimeError(f"--bind {bind} --port {port}: cannot listen for the Live Link stream "
                           f"({getattr(exc, 'strerror', None) or exc})") from None
    sock.settimeout(0.05)
    return sock


class _Loop:
    """The receive loop's state: the journal, the tracker and how to tell the user."""

    def __init__(self, journal: J.Journal, clock: Callable[[], float], log: Callable[[str], None]) -> None:
        self.journal, self.clock, self.log = journal, clock, log
        self.tracker = Tracker()
        self.seq = 0

    def packet(self, data: bytes, ts: float) -> None:
        """Decode, journal and count one datagram."""
        try:
            frame = P.decode(data)
        except P.PacketError as exc:
            self.tracker.counts.undecodable += 1
            if self.tracker.counts.undecodable == 1:
                self.log(f"livelink: skipping datagrams that are not Live Link Face packets ({exc}); counted from now on")
            return
        self.journal.append_packet(STREAM, self.seq, ts, data)
        self.seq += 1
        kept = self.tracker.offer(ts, frame)
        if kept == "refused-rate":
            self.log(f"livelink: refusing device {show(frame.device_id)} ({show(frame.subject)}) at "
                     f"{frame.rate_num}/{frame.rate_den} fps: a2f captures the stream at 30 or 60 fps (set the "
                     f"app's frame rate to 30 or 60)")
        elif kept == "refused-new":
            t = self.tracker
            self.log(f"livelink: refusing device {show(frame.device_id)} ({show(frame.subject)}, "
                     f"{frame.rate_num}/{frame.rate_den} fps): capturing {show(t.device)} ({show(t.subject)}, "
                     f"{t.rate[0]}/{t.rate[1]} fps) only")

    def progress(self, elapsed: float, audio_s: float) -> str:
        """One progress line."""
        t, c = self.tracker, self.tracker.counts
        if t.device is None:
            return f"livelink {elapsed:.0f} s: waiting for the app's stream; audio {audio_s:.1f} s"
        return (f"livelink {elapsed:.0f} s: {c.frames} frames from {show(t.subject)}, {t.dropped()} dropped, "
                f"{c.duplicated} duplicated, {c.reordered} reordered, {c.refused} refused; audio {audio_s:.1f} s")


def _receive(sock: socket.socket, loop: _Loop, stop: threading.Event, seconds: float | None,
             audio_s: Callable[[], float]) -> None:
    """Receive until `stop` is set or `seconds` of the clock have passed, then take in what is already queued."""
    start = loop.clock()
    shown = time.monotonic()
    while not stop.is_set() and (seconds is None or loop.clock() - start < seconds):
        try:
            data = sock.recv(P.MAX_PACKET + 1)  # longer datagrams arrive cut, and are refused by their size
        except socket.timeout:
            data = None
        if data is not None:
            loop.packet(data, loop.clock())
        if time.monotonic() - shown >= PROGRESS_S:
            shown = time.monotonic()
            loop.log(loop.progress(loop.clock() - start, audio_s()))
    sock.setblocking(False)
    while True:
        try:
            data = sock.recv(P.MAX_PACKET + 1)
        except (BlockingIOError, InterruptedError):
            return
        loop.packet(data, loop.clock())


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def capture_livelink(folder: Path, subset: str, actor: str, take: str, port: int = DEFAULT_PORT,
                     bind: str = "0.0.0.0", seconds: float | None = None, stop: threading.Event | None = None,
                     clock: Callable[[], float] = time.monotonic, open_audio=None, audio_rate: int = AUDIO_RATE,
                     log: Callable[[str], None] = _stderr) -> Session:
    """Record the app's stream and host audio into the empty folder `folder` until `stop` or `seconds`; crash-safe
    (`recover_livelink`). `open_audio` stands for sounddevice.InputStream (capture/file_audio.py in the tests)."""
    no_device: type[Exception] = RuntimeError
    if open_audio is None:
        try:  # fail before anything is written when host audio cannot work
            import sounddevice
        except (ImportError, OSError) as exc:
            raise RuntimeError(f"host audio needs the sounddevice package and PortAudio (apt install libportaudio2): {exc}") from None
        no_device = sounddevice.PortAudioError
    sock = open_socket(bind, port)
    session = Session(take_id=take, subset=subset, actor_id=actor, script="", face_region="full", rig="arkit52",
                      fps=60.0, camera={"model": MODEL, "serial": "", "listen": f"{bind}:{port}"},
                      audio=AudioInfo("audio.wav", audio_rate, 1, 0.0, 0), solver=SOLVER, video={}, source=SOURCE,
                      state="recording")
    session.write(folder)
    journal = J.Journal(folder)
    loop = _Loop(journal, clock, log)
    try:
        try:
            stream, audio, stamps, state = _audio_stream(folder, clock, audio_rate, open_audio)
        except no_device as exc:  # no input device, or it refuses the rate
            raise RuntimeError(f"host audio: cannot open the input device at {audio_rate} Hz ({exc})") from None
        try:
            stream.start()
            _receive(sock, loop, stop or threading.Event(), seconds, lambda: audio.samples / audio_rate)
        finally:
            stream.stop()
            audio.close()
            stamps.close()
    finally:
        sock.close()
        journal.close()
    session.counts.audio_xruns = state["xruns"]
    return finish(folder, session, undecodable=loop.tracker.counts.undecodable)


def _first_stamp(path: Path) -> float:
    """The capture time of the audio's first sample, from audio_clock.csv's first stamp; SessionError when none."""
    with open(path, encoding="utf-8") as fh:
        fh.readline(64)
        first = fh.readline(256).strip().split(",")
    try:
        sample, at = int(first[0]), float(first[1])
    except (ValueError, IndexError):
        raise SessionError(f"{path}: no audio was recorded (no stamp after the header)") from None
    if sample != 0 or not np.isfinite(at):
        raise SessionError(f"{path}: line 2: the first stamp is not sample 0 at a finite time")
    return at


def write_csv(path: Path, frames: list[P.FaceFrame]) -> None:
    """The frames as the app's CSV: Timecode, BlendshapeCount and the 61 curves in its column order (float32 exact)."""
    with durable.replacing(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(["Timecode", "BlendshapeCount", *P.csv_names()]) + "\n")
        for f in frames:
            values = ",".join(f"{v:.9g}" for v in P.to_csv_order(f.values).tolist())  # 9 digits: float32 round-trips
            fh.write(f"{P.timecode(f.frame, f.sub_frame, f.rate_num, f.rate_den)},{P.COUNT},{values}\n")


def finish(folder: Path, session: Session, undecodable: int = 0, recovered: bool = False) -> Session:
    """Build the take's export and session.json from its journal, then drop the journal."""
    tracker = Tracker()
    for _, ts, raw in J.read_packets(folder, STREAM, P.MAX_PACKET):
        try:
            tracker.offer(ts, P.decode(raw))
        except P.PacketError:
            undecodable += 1
    rows = tracker.ordered()
    if not rows and tracker.others:
        rates = ", ".join(sorted({f"{n}/{d}" for _, n, d in tracker.others}))
        raise SessionError(f"{folder}: no Live Link Face frame at 30 or 60 fps arrived ({tracker.counts.refused} "
                           f"packets at {rates} fps refused): set the app's frame rate to 30 or 60")
    if not rows:
        raise SessionError(f"{folder}: no Live Link Face frame arrived on {session.camera.get('listen', '?')}: "
                           f"set the app's Live Link target to this host and port")
    first_audio = _first_stamp(folder / "audio_clock.csv")
    write_csv(folder / SOLVER, [f for _, f in rows])
    arrival = np.array([ts for ts, _ in rows])
    times = np.array([P.csv_seconds(f.frame, f.sub_frame, f.rate_num, f.rate_den) for _, f in rows])  # as import reads
    shift = clock_shift(arrival, times)
    fps = rows[0][1].rate
    session.fps = fps
    session.camera.update(serial=tracker.device or "", subject=tracker.subject, rate=f"{tracker.rate[0]}/{tracker.rate[1]}")
    session.solver_time_shift_s = round(shift, 6)
    session.audio.first_sample_time = round(first_audio, 6)
    session.capture_start = round(float(times[0]) + shift, 6)
    session.capture_end = round(float(times[-1]) + shift + 1 / fps, 6)
    c = tracker.counts
    session.counts = Counts(frames=c.frames, dropped_frames=tracker.dropped(), audio_xruns=session.counts.audio_xruns,
                            duplicated_packets=c.duplicated, reordered_packets=c.reordered, refused_packets=c.refused,
                            undecodable_packets=undecodable)
    session.state = "recovered" if recovered else "complete"
    session.write(folder)
    J.Journal(folder).discard()
    return session


def recover_livelink(folder: Path) -> Session:
    """Finish a Live Link capture that was killed: its export from the journal, its audio's header patched."""
    from . import wav
    from .replay import recording_session

    session = recording_session(folder)
    audio = folder / session.audio.file
    if audio.is_file():
        wav.repair(audio)
    return finish(folder, session, recovered=True)
