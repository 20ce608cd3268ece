"""Streaming the model's frames to Unreal's Live Link plugin (`a2f infer --stream --livelink-udp HOST:PORT`).

Audio (a file played in real time, or the microphone) goes through the Streamer in chunks; its 30 FPS frames become
60 FPS rows on ARKit's 52 by the same function `--format livelink` writes with (`infer.livelink_rows`), and each
row leaves as one Live Link Face packet (protocol version 6, capture/livelink_proto.py) with frame time m / 60.
Row m is due when the audio clock reads `m / 60 + lead`: `lead` is the audio a row needs after its own time (the
model's window future, the deltas' reach and the analysis window's, the odd rows' next frame, one chunk) plus a margin
for the compute, so rows leave at 60 FPS on the audio's clock, a constant delay after their audio, whatever the
chunking. A file's audio clock is the host's from its first sample (it plays in real time); the microphone's is the
sound card's sample clock: the samples received, interpolated on the host clock for at most one block, so rows follow
the card's samples when its clock drifts from the host's.
"""

from __future__ import annotations

import math
import queue
import re
import signal
import socket
import sys
import threading
import time
import uuid
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from capture import livelink_proto as P
from dataset.rates import SAMPLE_RATE, SAMPLES_PER_FRAME

from .infer import Animator, Streamer, livelink_rows

FPS = 60  # rows a second sent, as the app sends
FPS_IN = 30.0  # the model's frames a second
DEFAULT_SUBJECT = "a2f"
CHUNK_MS = 10.0  # audio per chunk pushed (file) when --chunk-ms is not given
MARGIN_FLOOR_S = 0.010  # the least time allowed between a row's audio arriving and its packet being due
PROGRESS_S = 2.0  # seconds between progress lines
FLUSH_FRAMES = 2  # frames computed at a time when the input ends (the window's future: 36 frames)
SWITCH_S = 0.0005  # the interpreter's thread switch interval while streaming (Python's default is 5 ms)
POLL_S = 0.005  # while the model computes and the next row waits on audio yet to come, how often to look again
ARRIVALS_KEPT = 1 << 16  # microphone blocks whose arrival is kept (the tests read them): 25 min of 1024-sample blocks
_TARGET = re.compile(r"^(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<host>[A-Za-z0-9._-]+)):(?P<port>[0-9]{1,5})$")


def parse_target(text: str, flag: str = "--livelink-udp") -> tuple[str, int]:
    """(host, port) of `HOST:PORT` (`[v6]:PORT` for IPv6 addresses); ValueError naming the flag otherwise."""
    m = _TARGET.match(text or "")
    port = int(m["port"]) if m else 0
    if not m or not 1 <= port <= 65535:
        raise ValueError(f"{flag} {text!r}: expected HOST:PORT with a port 1-65535 (e.g. 127.0.0.1:11111)")
    return (m["v6"] or m["host"]), port


class Clock:
    """Monotonic seconds, `speed` times real time (1: the real clock; above 1: a replay faster than real time)."""

    def __init__(self, speed: float = 1.0) -> None:
        self.speed, self._t0 = speed, time.monotonic()

    def now(self) -> float:
        """The clock's reading in seconds."""
        return self._t0 + (time.monotonic() - self._t0) * self.speed

    def real_s(self, dt: float) -> float:
        """Real seconds that `dt` of this clock take."""
        return max(0.0, dt) / self.speed

    def sleep_until(self, t: float) -> None:
        """Return once the clock reads `t` or later."""
        while (dt := t - self.now()) > 0:
            time.sleep(self.real_s(dt))

    def wait(self, job: Future, until: float) -> None:
        """Return when `job` is done or the clock reads `until`."""
        futures_wait([job], timeout=None if until == math.inf else self.real_s(until - self.now()))


class VirtualClock(Clock):
    """A clock that only moves when slept on: a stream paced by it runs as fast as it computes (the tests)."""

    def __init__(self) -> None:
        super().__init__(math.inf)
        self.t = 0.0

    def now(self) -> float:
        """The virtual time."""
        return self.t

    def sleep_until(self, t: float) -> None:
        """Move the virtual time on to `t`."""
        self.t = max(self.t, t)

    def wait(self, job: Future, until: float) -> None:
        """Wait for `job`: computing takes no virtual time."""
        job.result()


class FileAudio:
    """A 44.1 kHz recording played in real time on `clock`: chunk i is handed over when its last sample has played."""

    def __init__(self, audio: np.ndarray, clock: Clock, chunk: int, stop: threading.Event | None = None) -> None:
        self.audio, self.clock, self.chunk, self.stop = audio, clock, max(1, chunk), stop or threading.Event()
        self.t0: float | None = None  # the clock when the first sample played
        self.at = 0

    def start(self) -> None:
        """Start playing."""
        self.t0 = self.clock.now()

    def host_time(self, audio_s: float) -> float:
        """When the audio clock reads `audio_s` (seconds of the recording): the host's, from its first sample."""
        return self.t0 + audio_s

    def delivered(self) -> int:
        """Samples handed over so far."""
        return self.at

    def next(self, until: float) -> tuple[np.ndarray, bool, float] | None:
        """The next chunk, whether it is the last and when it had played, once played; None when none is by `until`."""
        end = min(self.at + self.chunk, len(self.audio))
        due = self.t0 + end / SAMPLE_RATE
        if due > until:
            self.clock.sleep_until(until)
            return None
        self.clock.sleep_until(due)
        chunk, self.at = self.audio[self.at:end], end
        return chunk, end >= len(self.audio) or self.stop.is_set(), due

    def close(self) -> None:
        """Nothing to release."""


def open_microphone():
    """sounddevice.InputStream, or RuntimeError in one line when the package or PortAudio is missing."""
    try:
        import sounddevice as sd
    except (ImportError, OSError) as exc:
        raise RuntimeError(f"--mic needs the sounddevice package and PortAudio (apt install libportaudio2): {exc}") from None
    return sd.InputStream


class MicAudio:
    """Microphone blocks at 44.1 kHz mono from `open_stream` (sounddevice.InputStream, or capture/file_audio.py's
    file-backed stand-in). The audio clock is the card's: the samples received by the last block's arrival, then the
    host clock for at most one more block (a late block holds it back, an early one moves it on), so rows are paced
    by the samples the card has delivered, not by the host clock it drifts from; once the input ends, the host clock
    from the last block (the window's future still to flush)."""

    def __init__(self, open_stream: Callable, clock: Clock, stop: threading.Event | None = None,
                 blocksize: int | None = None) -> None:
        self.clock, self.stop = clock, stop or threading.Event()
        self.blocks: queue.Queue = queue.Queue()
        self.t0: float | None = None  # the first block's arrival less its length
        self.overflows = 0
        self.received, self.block = 0, 0  # samples the callback has had; the last block's
        self.arrivals: deque = deque(maxlen=ARRIVALS_KEPT)  # (samples received, host time) after each block
        self._lock = threading.Lock()
        size = {} if blocksize is None else {"blocksize": blocksize}
        self.stream = open_stream(samplerate=SAMPLE_RATE, channels=1, dtype="float32", callback=self._callback, **size)
        self._done = getattr(self.stream, "done", None)  # the file-backed stand-in says when its file has played

    def _callback(self, indata, frames, time_info, status) -> None:
        now = self.clock.now()
        self.overflows += bool(getattr(status, "input_overflow", False))
        with self._lock:
            if self.t0 is None:
                self.t0 = now - frames / SAMPLE_RATE
            self.received, self.block = self.received + frames, frames
            self.arrivals.append((self.received, now))
        self.blocks.put((np.array(indata[:, 0], np.float32), now))

    def _ended(self) -> bool:
        return self.stop.is_set() or (self._done is not None and self._done.is_set())

    def host_time(self, audio_s: float) -> float:
        """When the card's clock reads (or read) `audio_s` seconds of samples: on its way there from the block before
        the first that reached it, at most at that block's arrival; past the last block, up to one more block on (any
        distance once the input ended); inf while that waits for samples still to come."""
        with self._lock:
            if not self.arrivals:
                return math.inf
            n, k = audio_s * SAMPLE_RATE, len(self.arrivals)
            while k > 1 and self.arrivals[k - 2][0] >= n:  # the first kept block whose samples reach n
                k -= 1
            got, at = self.arrivals[k - 1]
            if got >= n:
                if k == 1:
                    return at - (got - n) / SAMPLE_RATE
                before, since = self.arrivals[k - 2]
                size = before - (self.arrivals[k - 3][0] if k > 2 else 0)  # the clock ran on at most this far
                return min(since + (n - before) / SAMPLE_RATE, at) if n - before <= size else at
            ahead = (n - got) / SAMPLE_RATE
            return at + ahead if ahead <= self.block / SAMPLE_RATE or self._ended() else math.inf

    def delivered(self) -> int:
        """Samples the card has delivered so far."""
        with self._lock:
            return self.received

    def start(self) -> None:
        """Start the input stream; RuntimeError in one line when the device will not start."""
        try:
            self.stream.start()
        except Exception as exc:  # sounddevice.PortAudioError
            raise RuntimeError(f"--mic: {exc}") from None

    def next(self, until: float) -> tuple[np.ndarray, bool, float] | None:
        """The next block, whether the input ended (stop set, or the source done) and when it came; None when none
        came by `until`."""
        while True:
            ended = self._ended()
            try:
                block, arrived = self.blocks.get(timeout=0 if ended else min(self.clock.real_s(until - self.clock.now()), 0.1))
            except queue.Empty:
                if ended:
                    return np.zeros(0, np.float32), True, self.clock.now()
                if self.clock.now() >= until:
                    return None
                continue
            return block, False, arrived

    def close(self) -> None:
        """Stop the input stream."""
        self.stream.stop()


class Sender:
    """A UDP socket sending one Live Link Face packet per row; send errors are counted, never raised."""

    def __init__(self, host: str, port: int, subject: str = DEFAULT_SUBJECT, device_id: str | None = None) -> None:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        self.sock = socket.socket(info[0], socket.SOCK_DGRAM)
        self.sock.connect(info[4])  # connected: ICMP unreachable comes back as a send error, counted
        self.subject = subject
        self.device_id = device_id or str(uuid.uuid5(uuid.NAMESPACE_DNS, f"{socket.gethostname()}.a2f"))  # 36 bytes, as the app's
        self.errors = 0
        self.first_error = ""
        P.encode(self._frame(0, np.zeros(P.COUNT, np.float32)))  # the subject checked (bounded) before anything is sent

    def _frame(self, m: int, values: np.ndarray) -> P.FaceFrame:
        return P.FaceFrame(self.device_id, self.subject, m, 0.0, FPS, 1, values)

    def send(self, m: int, values: np.ndarray) -> bool:
        """Send row `m` (61 values in packet order) with frame time m / 60; False when the send failed."""
        try:
            self.sock.send(P.encode(self._frame(m, values)))
            return True
        except OSError as exc:
            self.errors += 1
            self.first_error = self.first_error or str(exc)
            return False

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


def packet_values(rows: np.ndarray) -> np.ndarray:
    """ARKit rows (n, 52; 0-1, the app's CSV order) as packet values (n, 61; EARFaceBlendShape order, angles 0)."""
    full = np.zeros((len(rows), P.COUNT), np.float32)
    full[:, :rows.shape[1]] = rows
    return P.from_csv_order(full)


class Upsampler:
    """The Streamer's 30 FPS frames in, the 60 FPS ARKit rows `--format livelink` writes out, as soon as both
    frames around a row are in."""

    def __init__(self, animator: Animator) -> None:
        self.rig = animator.rig
        self.last: np.ndarray | None = None  # the last frame seen (a row between it and the next is still to come)
        self.n = 0  # frames seen
        livelink_rows(np.zeros((0, self.rig.width)), self.rig)  # a rig without ARKit channels refused up front

    def add(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row numbers, rows (n, 52)) that the new frames complete."""
        if not len(frames):
            return np.zeros(0, np.int64), np.zeros((0, 52))
        head = frames if self.last is None else np.concatenate([self.last[None], frames])
        start = self.n - (self.last is not None)
        m, rows = livelink_rows(head, self.rig, start, FPS_IN, FPS)
        if self.last is not None:  # the first row is the previous frame's, sent already
            m, rows = m[1:], rows[1:]
        self.last, self.n = frames[-1], self.n + len(frames)
        return m, rows


def lead_s(streamer: Streamer, chunk: int, margin: float) -> float:
    """Seconds from a row's own time to its packet being due: the audio it needs after that time (the model's window
    future, the deltas' reach and the analysis window's), the next frame for an odd row, one chunk, and `margin`."""
    future = ((streamer.edge + streamer.ahead) * SAMPLES_PER_FRAME + streamer.needs) / SAMPLE_RATE
    return future + 1 / FPS + chunk / SAMPLE_RATE + margin


def margin_s(animator: Animator, chunk: int) -> float:
    """Compute time to allow each row: twice the slowest push that made frames on a throwaway stream of silence
    (features and network; ten, after two to warm up), plus MARGIN_FLOOR_S."""
    s, silence, times = Streamer(animator), np.zeros(chunk, np.float32), []
    while len(times) < 12:
        t0 = time.perf_counter()
        if len(s.push(silence)):
            times.append(time.perf_counter() - t0)
    return MARGIN_FLOOR_S + 2 * max(times[2:])


@dataclass
class StreamLog:
    """Per row sent: its number, when it was due, when sent, and when the chunk that completed it came in (played,
    or arrived from the microphone)."""

    rows: list[int] = field(default_factory=list)
    due: list[float] = field(default_factory=list)
    sent: list[float] = field(default_factory=list)
    came_in: list[float] = field(default_factory=list)
    samples: list[int] = field(default_factory=list)  # samples the source had delivered when the row was sent
    values: list[np.ndarray] = field(default_factory=list)  # packet-order values, kept when asked (-o, the tests)
    frames30: list[np.ndarray] = field(default_factory=list)  # the model's 30 FPS frames, kept when asked
    push_s: list[float] = field(default_factory=list)  # compute time of each chunk (features, network, rows)
    errors: int = 0
    first_error: str = ""
    steady: int = 0  # rows made before the last push (the rows after it were its flush of the window's future)
    lead_s: float = 0.0  # a row's due time minus its own audio time (lead_s): due - lead_s is when its audio played

    def add(self, row: int, due: float, sent: float, came_in: float) -> None:
        """Record one row sent."""
        self.rows.append(row)
        self.due.append(due)
        self.sent.append(sent)
        self.came_in.append(came_in)


class _Pacer:
    """Rows waiting for their due time, sent by the calling thread while the model computes in a worker."""

    def __init__(self, source, sender: Sender, clock: Clock, lead: float, log: StreamLog, keep: bool,
                 animator: Animator) -> None:
        self.source, self.sender, self.clock, self.lead, self.log, self.keep = source, sender, clock, lead, log, keep
        self.animator = animator
        self.pending: deque = deque()  # (row number, packet values, when its chunk came in)

    def due(self) -> float:
        """When the next row is due: when the audio clock reads its time plus the lead (inf when none waits, or
        while the audio that moves the clock there is still to come)."""
        return self.source.host_time(self.pending[0][0] / FPS + self.lead) if self.pending else math.inf

    def send_due(self) -> None:
        """Send every row whose time has come, in order."""
        while self.pending and (t_due := self.due()) <= self.clock.now():
            m, values, t_in = self.pending.popleft()
            self.sender.send(m, values)
            self.log.add(m, t_due, self.clock.now(), t_in)
            self.log.samples.append(self.source.delivered())
            if self.keep:
                self.log.values.append(values)
        self.log.errors, self.log.first_error = self.sender.errors, self.sender.first_error

    def compute(self, pool: ThreadPoolExecutor, work: Callable, t_in: float) -> int:
        """Run `work` (a chunk's frames and rows) in `pool`, sending what falls due meanwhile; queue its rows and
        return how many frames it made."""
        t0 = self.clock.now()
        job = pool.submit(work)
        while not job.done():
            self.send_due()
            until = self.due()
            self.clock.wait(job, until if until < math.inf else self.clock.now() + POLL_S)
        frames, m, rows = job.result()
        self.log.push_s.append(self.clock.now() - t0)
        self.pending.extend(zip(m.tolist(), packet_values(rows), [t_in] * len(m)))
        if self.keep and len(frames):
            self.log.frames30.append(frames)
        return len(frames)


def stream(streamer: Streamer, source, sender: Sender, clock: Clock, lead: float, keep: bool = False,
           progress: Callable[[StreamLog], None] | None = None) -> StreamLog:
    """Push the source's chunks through `streamer` and send every 60 FPS row at its due time; returns the log."""
    up, log = Upsampler(streamer.a), StreamLog(lead_s=lead)
    pacer = _Pacer(source, sender, clock, lead, log, keep, streamer.a)

    def work(chunk: np.ndarray, final: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        frames = streamer.push(chunk, final=final, limit=FLUSH_FRAMES if final else None)
        return (frames, *up.add(frames))

    switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_S)  # the sender waits at most this long for the GIL while features compute
    try:
        _run(pacer, source, work, progress)
    finally:
        sys.setswitchinterval(switch)
    return log


def _run(pacer: _Pacer, source, work: Callable, progress: Callable[[StreamLog], None] | None) -> None:
    """The stream's loop: chunks in as they come, the model in a worker thread, rows out when due."""
    clock, log, done = pacer.clock, pacer.log, False
    next_progress = clock.now() + PROGRESS_S
    window = torch.zeros(1, pacer.animator.params.window_frames, pacer.animator.params.dim)
    with ThreadPoolExecutor(1, thread_name_prefix="a2f-livelink", initializer=pacer.animator.run, initargs=(window,)) as pool:
        source.start()
        while not done or pacer.pending:
            if not done and (got := source.next(pacer.due())) is not None:
                chunk, done, t_in = got
                if done:
                    log.steady = len(log.rows) + len(pacer.pending)
                pacer.compute(pool, lambda: work(chunk, done), t_in)
                while done and pacer.compute(pool, lambda: work(chunk[:0], True), t_in):
                    pass  # the window's future, flushed a few frames at a time so rows keep leaving on time
            elif done:
                clock.sleep_until(pacer.due())
            pacer.send_due()
            if progress is not None and clock.now() >= next_progress:
                progress(log)
                next_progress = clock.now() + PROGRESS_S


@dataclass(frozen=True)
class Figures:
    """What a stream achieved: frames, duration, rate and jitter; the processing latency (a chunk coming in to the rows
    it completes leaving) and the end-to-end latency (a row's own audio playing to its packet leaving: the lead, at
    least the model's lookahead, plus any lateness)."""

    frames: int
    duration_s: float
    fps: float
    jitter_ms: float  # standard deviation of the intervals between packets
    late_max_ms: float  # the latest a packet left after its due time
    latency_median_ms: float
    latency_p99_ms: float
    errors: int
    end_to_end_median_ms: float = 0.0
    end_to_end_p99_ms: float = 0.0


def figures(log: StreamLog) -> Figures:
    """The figures of a stream's log."""
    sent = np.asarray(log.sent)
    n = len(sent)
    duration = float(sent[-1] - sent[0]) if n > 1 else 0.0
    gaps = np.diff(sent)
    steady = max(1, log.steady)  # the final push's flush waits for its pace, not for audio
    latency = 1000 * (sent[:steady] - np.asarray(log.came_in[:steady])) if n else np.zeros(1)
    end_to_end = 1000 * (sent - (np.asarray(log.due) - log.lead_s)) if n else np.zeros(1)
    return Figures(n, duration, (n - 1) / duration if duration > 0 else 0.0,
                   1000 * float(gaps.std()) if len(gaps) else 0.0,
                   1000 * float(np.max(sent - np.asarray(log.due))) if n else 0.0,
                   float(np.median(latency)), float(np.percentile(latency, 99)), log.errors,
                   float(np.median(end_to_end)), float(np.percentile(end_to_end, 99)))


def summary(f: Figures, target: str, subject: str, lookahead_s: float, first_error: str = "") -> str:
    """The closing line."""
    err = f"; {f.errors} send error(s) (first: {first_error})" if f.errors else "; no send errors"
    return (f"sent {f.frames} frames to {target} as subject {subject!r} in {f.duration_s:.2f} s ({f.fps:.2f} FPS, "
            f"jitter {f.jitter_ms:.2f} ms); processing (audio chunk in to its frames sent): median "
            f"{f.latency_median_ms:.1f} ms, p99 {f.latency_p99_ms:.1f} ms; end to end (a frame's audio to its packet): "
            f"median {f.end_to_end_median_ms:.0f} ms, p99 {f.end_to_end_p99_ms:.0f} ms, at least the model's "
            f"{lookahead_s:.3f} s lookahead{err}")


def _progress(log: StreamLog) -> None:
    print(f"livelink: {len(log.rows)} frames sent ({len(log.rows) / FPS:.1f} s), {log.errors} send error(s)",
          file=sys.stderr, flush=True)


def _stop_on_signals(stop: threading.Event) -> Callable[[], None]:
    """SIGINT and SIGTERM set `stop` (the stream then flushes and ends); returns the restorer."""
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    return lambda: [signal.signal(s, h) for s, h in old.items()]


def cmd_livelink(args, animator: Animator, audio: np.ndarray | None) -> np.ndarray:
    """Stream to `args.livelink_udp` (the file `audio`, or the microphone with --mic); returns the 30 FPS frames."""
    from dag.errors import UserError

    try:
        host, port = parse_target(args.livelink_udp)
        if not args.subject.strip():
            raise ValueError("--subject: give a name (Unreal lists the stream by it)")
        streamer = Streamer(animator)
        Upsampler(animator)
        opener = open_microphone() if args.mic else None
        sender = Sender(host, port, args.subject)
    except (ValueError, RuntimeError) as exc:  # PacketError (the subject's length) is a ValueError
        raise UserError(f"--subject: {exc}" if isinstance(exc, P.PacketError) else str(exc), code=2) from None
    except OSError as exc:  # name resolution
        raise UserError(f"--livelink-udp {args.livelink_udp!r}: {exc}", code=2) from None
    clock, stop = Clock(), threading.Event()
    chunk = int((CHUNK_MS if args.chunk_ms is None else args.chunk_ms) / 1000 * SAMPLE_RATE)  # checked by infer_cmd
    try:
        source = MicAudio(opener, clock, stop, chunk) if args.mic else FileAudio(audio, clock, chunk, stop)
    except Exception as exc:  # sounddevice.PortAudioError: no input device, or one that cannot open 44.1 kHz mono
        sender.close()
        raise UserError(f"--mic: {exc}", code=2) from None
    torch.set_num_threads(1)  # one window every 33 ms: a second thread only contends on a small machine (bench/livelink_stream.py)
    lead = lead_s(streamer, chunk, margin_s(animator, chunk))
    restore = _stop_on_signals(stop)
    print(f"streaming to {host}:{port} as subject {args.subject!r} at {FPS} FPS from the "
          f"{'microphone' if args.mic else 'file'} (Ctrl-C stops)", file=sys.stderr, flush=True)
    try:
        log = stream(streamer, source, sender, clock, lead, keep=True, progress=_progress)
    except RuntimeError as exc:  # the microphone would not start
        raise UserError(str(exc), code=2) from None
    finally:
        restore()
        source.close()
        sender.close()
    print(summary(figures(log), f"{host}:{port}", args.subject, streamer.lookahead_frames / FPS_IN, log.first_error))
    return np.concatenate(log.frames30) if log.frames30 else np.zeros((0, animator.rig.width), np.float32)
