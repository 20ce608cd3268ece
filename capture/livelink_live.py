"""Live capture from the Live Link Face app (`a2f capture --livelink`): its UDP stream and host audio stamped on one
clock, into a raw take folder that `import` reads as any Live Link Face take.

Every packet whose decision a replay must see again is journalled as it arrives (its bytes and its arrival time on
the host clock): the frames kept and the first packet of each other device, subject or rate named
(capture/livelink_track.py); the rest (refused again, duplicates, garbage) are only counted, in a tally record at
most every TALLY_S, so a flood does not fill the disk, and the journal has a per-take ceiling. The take's files are
built from the journal alone, at a clean stop and by `a2f capture --recover` after a kill alike. The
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
from pathlib import Path
from typing import Callable

import numpy as np

from dag import durable
from dag.errors import show

from . import journal as J
from . import livelink_proto as P
from .live import AUDIO_RATE, _audio_stream
from .livelink_track import JOURNALLED, MAX_OTHERS, Tally, Tracker, describe
from .session import AudioInfo, Counts, Session, SessionError

DEFAULT_PORT = 11111  # the app's default Live Link target port
SOURCE = "livelink"  # session.json `source` of a take captured from the app's stream
MODEL = "Live Link Face"
STREAM = "livelink"  # the journal's stream name: the packets whose decision a replay must see again
TALLY = "livelink-tally"  # the journal's stream of Tally records: the packets it does not hold, counted
TALLY_S = 0.5  # seconds of the clock between tally records while packets go uncounted in the journal
MAX_JOURNAL_BYTES = 256 << 20  # per take: about 3 h of a 60 fps stream (about 22 kB/s), then the capture stops
SOLVER = "solver.csv"
RCVBUF = 4 << 20  # bytes of datagrams the kernel may queue while the loop writes (about 5,000 packets)
PROGRESS_S = 2.0  # seconds between progress lines
SHIFT_WINDOW_S = 1.0  # frames whose delay is further than this from the median delay are not the clock's
SHIFT_PERCENTILE = 2.0  # the clock: this low percentile of the delays (the least-delayed packets, one outlier aside)


def clock_shift(arrival: np.ndarray, times: np.ndarray) -> float:
    """The host clock minus the frames' clock: a low percentile of the delays (arrival - frame time) among those
    within SHIFT_WINDOW_S of the median, so that no single frame stamped in the future moves the take."""
    delay = np.asarray(arrival, np.float64) - np.asarray(times, np.float64)
    near = delay[np.abs(delay - np.median(delay)) <= SHIFT_WINDOW_S]
    return float(np.percentile(near, SHIFT_PERCENTILE))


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


class JournalFull(RuntimeError):
    """The take's journal reached its ceiling (MAX_JOURNAL_BYTES, or capture_livelink's max_journal_bytes)."""


class _Loop:
    """The receive loop's state: the tracker, the journal of the packets it must replay, the tally of the rest, and
    how to tell the user."""

    def __init__(self, journal: J.Journal, clock: Callable[[], float], log: Callable[[str], None],
                 device: str | None = None, subject: str | None = None,
                 max_bytes: int = MAX_JOURNAL_BYTES) -> None:
        self.journal, self.clock, self.log = journal, clock, log
        self.tracker = Tracker(device, subject)
        self.tally = Tally()
        self.seq = self.tallies = self.bytes = 0
        self.max_bytes = max_bytes
        self.tallied: tuple[float, bytes] = (float("-inf"), Tally().pack())  # when, and what, was last written

    def _append(self, stream: str, seq: int, ts: float, payload: bytes) -> None:
        size = J._HEAD.size + len(payload)
        if self.bytes + size > self.max_bytes:
            raise JournalFull(f"{self.journal.dir}: the take's journal reached its ceiling of {self.max_bytes:,} "
                              f"bytes (livelink_live.MAX_JOURNAL_BYTES): capture stopped")
        self.journal.append_packet(stream, seq, ts, payload)
        self.bytes += size

    def packet(self, data: bytes, ts: float) -> None:
        """Decode and decide one datagram; journal it if a replay must decide it again, else count it."""
        try:
            frame = P.decode(data)
        except P.PacketError as exc:
            self.tracker.counts.undecodable += 1
            self.tally.count("undecodable")
            if self.tracker.counts.undecodable == 1:
                self.log(f"livelink: skipping datagrams that are not Live Link Face packets ({exc}); counted from now on")
            self.idle(ts)
            return
        decision = self.tracker.offer(ts, frame)
        if decision in JOURNALLED:
            self._append(STREAM, self.seq, ts, data)
            self.seq += 1
        else:
            self.tally.count(decision)
        self._tell(decision, frame)
        self.idle(ts)

    def idle(self, ts: float, force: bool = False) -> None:
        """Journal the tally when it changed, at most every TALLY_S of the clock (or now, with `force`)."""
        record = self.tally.pack()
        if record != self.tallied[1] and (force or ts - self.tallied[0] >= TALLY_S):
            self._append(TALLY, self.tallies, ts, record)
            self.tallies += 1
            self.tallied = (ts, record)

    def _tell(self, decision: str, frame: P.FaceFrame) -> None:
        t = self.tracker
        other = (frame.device_id, frame.subject, frame.rate_num, frame.rate_den)
        if decision == "refused-rate":
            self.log(f"livelink: refusing device {show(frame.device_id)} ({show(frame.subject)}) at "
                     f"{frame.rate_num}/{frame.rate_den} fps: a2f captures the stream at 30 or 60 fps (set the "
                     f"app's frame rate to 30 or 60)")
        elif decision == "refused-filter":
            self.log(f"livelink: refusing device {describe(other)}: capturing {_asked(*t.want)} only")
        elif decision == "refused-new":
            self.log(f"livelink: refusing device {describe(other)}: capturing {show(t.device)} ({show(t.subject)}, "
                     f"{t.rate[0]}/{t.rate[1]} fps) only")
        elif decision == "refused-unlisted" and t.counts.unlisted == 1:
            self.log(f"livelink: over {MAX_OTHERS} other devices, subjects or rates: the rest are counted, not named")

    def summary(self) -> str:
        """The closing log line: what the journal holds and what it only counted."""
        t, c = self.tally, self.tracker.counts
        return (f"livelink: journal {self.bytes:,} bytes ({c.frames} frames, {len(self.tracker.others)} other "
                f"devices' first packets, {self.tallies} tallies); counted only: {t.refused} refused ({t.unlisted} "
                f"of devices not named), {t.duplicated} duplicated, {t.undecodable} not face packets")

    def progress(self, elapsed: float, audio_s: float) -> str:
        """One progress line."""
        t, c = self.tracker, self.tracker.counts
        if t.device is None:
            return (f"livelink {elapsed:.0f} s: waiting for the app's stream ({c.refused} packets refused); "
                    f"audio {audio_s:.1f} s")
        return (f"livelink {elapsed:.0f} s: {c.frames} frames from {show(t.subject)}, {t.dropped()} dropped, "
                f"{c.duplicated} duplicated, {c.reordered} reordered, {c.refused} refused; audio {audio_s:.1f} s")


def _asked(device: str | None, subject: str | None) -> str:
    """What --device / --subject asked for, in words."""
    parts = ([f"device {show(device)}"] if device is not None else []) + (
        [f"subject {show(subject)}"] if subject is not None else [])
    return " and ".join(parts) or "the first device"


def _receive(sock: socket.socket, loop: _Loop, stop: threading.Event, seconds: float | None,
             audio_s: Callable[[], float]) -> None:
    """Receive until `stop` is set or `seconds` of the clock have passed, then take in what is already queued (at
    most what the socket's buffer holds: a flood that goes on does not hold the stop)."""
    start = loop.clock()
    shown = time.monotonic()
    while not stop.is_set() and (seconds is None or loop.clock() - start < seconds):
        try:
            data = sock.recv(P.MAX_PACKET + 1)  # longer datagrams arrive cut, and are refused by their size
        except socket.timeout:
            data = None
        if data is not None:
            loop.packet(data, loop.clock())
        else:
            loop.idle(loop.clock())
        if time.monotonic() - shown >= PROGRESS_S:
            shown = time.monotonic()
            loop.log(loop.progress(loop.clock() - start, audio_s()))
    sock.setblocking(False)
    for _ in range(RCVBUF // P.MIN_PACKET):
        try:
            data = sock.recv(P.MAX_PACKET + 1)
        except (BlockingIOError, InterruptedError):
            return
        loop.packet(data, loop.clock())


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _host_audio(open_audio):
    """sounddevice.InputStream (or the stand-in given) and the error it raises for a missing or refusing device;
    RuntimeError in one line, before anything is written, when host audio cannot work."""
    if open_audio is not None:
        return open_audio, RuntimeError
    try:
        import sounddevice
    except (ImportError, OSError) as exc:
        raise RuntimeError(f"host audio needs the sounddevice package and PortAudio (apt install libportaudio2): {exc}") from None
    return None, sounddevice.PortAudioError


def capture_livelink(folder: Path, subset: str, actor: str, take: str, port: int = DEFAULT_PORT,
                     bind: str = "0.0.0.0", seconds: float | None = None, stop: threading.Event | None = None,
                     clock: Callable[[], float] = time.monotonic, open_audio=None, audio_rate: int = AUDIO_RATE,
                     log: Callable[[str], None] = _stderr, device: str | None = None, subject: str | None = None,
                     max_journal_bytes: int = MAX_JOURNAL_BYTES) -> Session:
    """Record the app's stream (only `device`'s and/or `subject`'s packets, when given) and host audio into the
    empty folder `folder` until `stop` or `seconds`; crash-safe (`recover_livelink`). `open_audio` stands for
    sounddevice.InputStream (capture/file_audio.py in the tests). JournalFull when the journal reaches
    `max_journal_bytes` (the take is then finished by `recover_livelink`)."""
    open_audio, no_device = _host_audio(open_audio)
    sock = open_socket(bind, port)
    session = Session(take_id=take, subset=subset, actor_id=actor, script="", face_region="full", rig="arkit52",
                      fps=60.0, camera={"model": MODEL, "serial": "", "listen": f"{bind}:{port}",
                                        "only_device": device, "only_subject": subject},
                      audio=AudioInfo("audio.wav", audio_rate, 1, 0.0, 0), solver=SOLVER, video={}, source=SOURCE,
                      state="recording")
    session.write(folder)
    journal = J.Journal(folder)
    loop = _Loop(journal, clock, log, device, subject, max_journal_bytes)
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
        loop.max_bytes += Tally.SIZE + J._HEAD.size  # the last tally always goes in: the counts recover exactly
        loop.idle(clock(), force=True)
        log(loop.summary())
        journal.close()
    session.counts.audio_xruns = state["xruns"]
    return finish(folder, session)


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


class NoFrames(SessionError):
    """A take whose journal holds no frame of the stream asked for: nothing to finish, nothing to recover."""


def replay(folder: Path, session: Session) -> Tracker:
    """The journal's packets decided again by a tracker asking what the capture asked (session.json's camera), its
    counts with the last tally's of the packets the journal only counted."""
    camera = session.camera
    tracker = Tracker(camera.get("only_device"), camera.get("only_subject"))
    for _, ts, raw in J.read_packets(folder, STREAM, P.MAX_PACKET):
        try:
            tracker.offer(ts, P.decode(raw))
        except P.PacketError:
            tracker.counts.undecodable += 1
    tally = Tally()
    for _, _, raw in J.read_packets(folder, TALLY, Tally.SIZE):
        tally = Tally.unpack(raw)
    c = tracker.counts
    c.refused, c.unlisted = c.refused + tally.refused, c.unlisted + tally.unlisted
    c.duplicated, c.undecodable = c.duplicated + tally.duplicated, c.undecodable + tally.undecodable
    return tracker


def _no_frames(folder: Path, session: Session, tracker: Tracker) -> NoFrames:
    """The one-line error for a take without a frame: what was asked, and what was seen instead."""
    c, listen = tracker.counts, session.camera.get("listen", "?")
    if any(tracker.wants(device, subject) for device, subject, _, _ in tracker.others):
        rates = ", ".join(sorted({f"{n}/{r}" for d, s, n, r in tracker.others if tracker.wants(d, s)}))
        return NoFrames(f"{folder}: no Live Link Face frame at 30 or 60 fps arrived ({c.refused} packets at {rates} "
                        f"fps refused): set the app's frame rate to 30 or 60")
    if tracker.want != (None, None):
        return NoFrames(f"{folder}: no Live Link Face frame from {_asked(*tracker.want)} arrived on {listen} "
                        f"({c.refused} packets refused, from {tracker.seen()}): check --device / --subject")
    return NoFrames(f"{folder}: no Live Link Face frame arrived on {listen}: set the app's Live Link target to this "
                    f"host and port")


def finish(folder: Path, session: Session, recovered: bool = False) -> Session:
    """Build the take's export and session.json from its journal, then drop the journal."""
    tracker = replay(folder, session)
    rows = tracker.ordered()
    if not rows:
        raise _no_frames(folder, session, tracker)
    first_audio = _first_stamp(folder / "audio_clock.csv")
    write_csv(folder / SOLVER, [f for _, f in rows])
    arrival = np.array([ts for ts, _ in rows])
    times = P.unwrap_days([P.csv_seconds(f.frame, f.sub_frame, f.rate_num, f.rate_den) for _, f in rows])  # as import reads
    shift = clock_shift(arrival, times)
    fps = rows[0][1].rate
    session.fps = fps
    session.camera.update(serial=tracker.device or "", subject=tracker.subject, rate=f"{tracker.rate[0]}/{tracker.rate[1]}",
                          refused_streams=[list(o) for o in tracker.others], refused_unlisted=tracker.counts.unlisted)
    session.solver_time_shift_s = round(shift, 6)
    session.audio.first_sample_time = round(first_audio, 6)
    session.capture_start = round(float(times[0]) + shift, 6)
    session.capture_end = round(float(times[-1]) + shift + 1 / fps, 6)
    c = tracker.counts
    session.counts = Counts(frames=c.frames, dropped_frames=tracker.dropped(), audio_xruns=session.counts.audio_xruns,
                            duplicated_packets=c.duplicated, reordered_packets=c.reordered, refused_packets=c.refused,
                            undecodable_packets=c.undecodable)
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
