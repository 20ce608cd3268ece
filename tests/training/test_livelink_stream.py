"""`a2f infer --stream --livelink-udp`: the model's frames to a Live Link receiver over 127.0.0.1, decoded by
pylivelinkface, equal to `a2f infer --format livelink`, paced at 60 FPS on the audio's clock (a virtual clock here:
no wall-clock figures are asserted)."""

from __future__ import annotations

import csv
import socket
import threading

import numpy as np
import pytest
import torch

from capture import livelink_proto as P
from capture.file_audio import FileInputStream
from tests.conftest import a2f
from training import livelink_stream as L
from training.infer import Animator, Streamer, load_audio_44k

pytest.importorskip("pylivelinkface")  # the dev extra's independent protocol peer

from tests.capture.livelink_peer import decode as peer_decode  # noqa: E402

from .test_infer import checkpoint, speech  # noqa: E402,F401  (module fixtures: a tiny trained model, 6 s of speech)

CHUNK = 441  # 10 ms


@pytest.fixture
def one_thread():
    """Torch on one thread while a test streams (two contend on a small shared machine)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


class Receiver:
    """A UDP socket on 127.0.0.1 whose thread keeps every datagram until stopped."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.packets: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            try:
                self.packets.append(self.sock.recv(4096))
            except socket.timeout:
                if self._stop.is_set():
                    return

    def close(self) -> list[bytes]:
        """Stop once the socket is drained; the datagrams received."""
        self._stop.set()
        self._thread.join()
        self.sock.close()
        return self.packets


def livelink_csv(path) -> np.ndarray:
    """The 61 curves of `a2f infer --format livelink`'s CSV, in packet order."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))[1:]
    return P.from_csv_order(np.array([[float(v) for v in r[2:]] for r in rows]))


@pytest.fixture(scope="module")
def reference(checkpoint, speech, tmp_path_factory):  # noqa: F811
    """`a2f infer AUDIO --format livelink`'s rows (offline) for the speech."""
    out = tmp_path_factory.mktemp("ref") / "anim.csv"
    a2f(out.parent, "infer", str(speech), "--checkpoint", str(checkpoint), "-o", str(out), "--format", "livelink",
        check=True)
    return livelink_csv(out)


def decoded(packets: list[bytes]) -> tuple[np.ndarray, np.ndarray, list]:
    """pylivelinkface's reading of each packet: frame times (s), values (n, 61) in packet order, the faces."""
    faces = []
    for data in packets:
        found, face = peer_decode(data)
        assert found
        faces.append(face)
    times = np.array([(f._frames + f._sub_frame) * f._denominator / f.fps for f in faces])
    return times, np.array([f._blend_shapes for f in faces]), faces


def test_receiver_gets_every_frame_in_order_equal_to_format_livelink(checkpoint, speech, reference, one_thread):  # noqa: F811
    animator = Animator.load(checkpoint)
    rx, clock, s = Receiver(), L.VirtualClock(), Streamer(animator)
    log = L.stream(s, L.FileAudio(load_audio_44k(speech), clock, CHUNK), L.Sender("127.0.0.1", rx.port), clock,
                   L.lead_s(s, CHUNK, 0.02))
    times, values, faces = decoded(rx.close())
    assert len(times) == len(reference) == 359  # 6 s at 30 FPS is 180 frames: 359 rows at 60 FPS
    assert np.array_equal(times, np.arange(len(reference)) / 60)  # every frame, in order, frame number / 60
    assert {(f.name, f.fps, f._denominator) for f in faces} == {("a2f", 60, 1)} and log.errors == 0
    assert np.abs(values - reference).max() < 1e-6


def test_rows_leave_at_60_fps_on_the_audio_clock_a_constant_lead_after_their_audio(checkpoint, speech, one_thread):  # noqa: F811
    animator = Animator.load(checkpoint)
    rx, clock, s = Receiver(), L.VirtualClock(), Streamer(animator)
    source = L.FileAudio(load_audio_44k(speech), clock, CHUNK)
    lead = L.lead_s(s, CHUNK, 0.02)
    log = L.stream(s, source, L.Sender("127.0.0.1", rx.port), clock, lead)
    rx.close()
    sent = np.array(log.sent) - source.t0
    assert np.allclose(sent, np.arange(359) / 60 + lead, atol=1e-9)  # each row sent when due: 60 FPS, never late
    assert lead == pytest.approx(1.2 + 1 / 60 + 0.01 + 0.02, abs=0.02)  # the window's future, an odd row's next frame, a chunk
    came_in = np.array(log.came_in[:log.steady]) - source.t0
    assert np.all(sent[:log.steady] >= came_in)  # no row leaves before the audio that completes it has played


def test_microphone_blocks_stream_the_same_rows(checkpoint, speech, reference, tmp_path, one_thread):  # noqa: F811
    """--mic's path with the file-backed stand-in for sounddevice's InputStream, at 4x real time."""
    import soundfile as sf

    wav = tmp_path / "speech44k.wav"
    sf.write(wav, load_audio_44k(speech), 44100, subtype="FLOAT")
    animator = Animator.load(checkpoint)
    rx, clock, s = Receiver(), L.Clock(speed=4.0), Streamer(animator)
    source = L.MicAudio(FileInputStream(wav, clock.now, block=CHUNK), clock)
    L.stream(s, source, L.Sender("127.0.0.1", rx.port, subject="Mic"), clock, L.lead_s(s, CHUNK, 0.05))
    source.close()
    times, values, faces = decoded(rx.close())
    assert np.array_equal(times, np.arange(len(reference)) / 60) and faces[0].name == "Mic"
    assert np.abs(values - reference).max() < 1e-6


def test_send_errors_are_counted_and_the_stream_goes_on(checkpoint, speech, one_thread):  # noqa: F811
    closed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    closed.bind(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()  # nobody listens: loopback answers ICMP port unreachable, the next send fails
    animator = Animator.load(checkpoint)
    clock, s = L.VirtualClock(), Streamer(animator)
    log = L.stream(s, L.FileAudio(load_audio_44k(speech)[:44100], clock, CHUNK), L.Sender("127.0.0.1", port), clock,
                   L.lead_s(s, CHUNK, 0.02))
    assert len(log.rows) == 59 and log.rows == list(range(59))  # 1 s: 30 frames, 59 rows, all tried
    assert 0 < log.errors < 59 and "refused" in log.first_error.lower()
    line = L.summary(L.figures(log), f"127.0.0.1:{port}", "a2f", 1.2, log.first_error)
    assert f"sent 59 frames to 127.0.0.1:{port}" in line and f"{log.errors} send error(s)" in line


def test_cli_streams_a_file_in_real_time_and_says_what_it_sent(checkpoint, speech, tmp_path):  # noqa: F811
    import soundfile as sf

    short = tmp_path / "short.wav"
    sf.write(short, load_audio_44k(speech)[:44100], 44100, subtype="FLOAT")  # 1 s
    ref = tmp_path / "ref.csv"
    a2f(tmp_path, "infer", str(short), "--checkpoint", str(checkpoint), "-o", str(ref), "--format", "livelink", check=True)
    rx = Receiver()
    proc = a2f(tmp_path, "infer", str(short), "--checkpoint", str(checkpoint), "--stream", "--livelink-udp",
               f"127.0.0.1:{rx.port}", "--subject", "Face1")
    times, values, faces = decoded(rx.close())
    assert proc.returncode == 0, proc.stderr
    assert np.array_equal(times, np.arange(59) / 60) and faces[0].name == "Face1"
    assert np.abs(values - livelink_csv(ref)).max() < 1e-6
    assert f"sent 59 frames to 127.0.0.1:{rx.port} as subject 'Face1'" in proc.stdout and "FPS" in proc.stdout


def test_summary_reports_processing_and_end_to_end_latency():
    log = L.StreamLog(lead_s=1.25)
    for m in range(100):
        due = 10.0 + m / 60 + 1.25
        log.add(m, due, due + (0.004 if m == 50 else 0.001), due - 0.030)  # each row 1 ms after due, one 4 ms
    log.steady = 100
    f = L.figures(log)
    assert f.latency_median_ms == pytest.approx(31.0) and f.end_to_end_median_ms == pytest.approx(1251.0)
    assert f.end_to_end_p99_ms == pytest.approx(1251.0 + 0.01 * 3, abs=0.01)
    line = L.summary(f, "127.0.0.1:9", "a2f", 1.2)
    assert ("processing (audio chunk in to its frames sent): median 31.0 ms, p99 31.0 ms; end to end (a frame's "
            "audio to its packet): median 1251 ms, p99 1251 ms, at least the model's 1.200 s lookahead") in line


@pytest.mark.parametrize("flag,value,message", [
    ("--chunk-ms", "nan", "--chunk-ms nan: expected a positive number of milliseconds"),
    ("--chunk-ms", "inf", "--chunk-ms inf: expected a positive number of milliseconds"),
    ("--chunk-ms", "0", "--chunk-ms 0: expected a positive number of milliseconds"),
    ("--chunk-ms", "-5", "--chunk-ms -5: expected a positive number of milliseconds"),
    ("-o", "{tmp}/missing/out.csv", "-o {tmp}/missing/out.csv: no folder {tmp}/missing to write it in")])
def test_bad_chunk_ms_or_output_folder_is_one_line_before_anything_loads(tmp_path, flag, value, message):
    value, message = value.format(tmp=tmp_path), message.format(tmp=tmp_path)
    args = ["infer", "speech.wav", "--checkpoint", "none.pt", "--stream", "--livelink-udp", "127.0.0.1:9"]
    proc = a2f(tmp_path, *args, flag, value)  # neither the audio nor the checkpoint exists: checked after the flags
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"a2f: error: {message}"), proc.stderr


@pytest.mark.parametrize("target", ["localhost", "127.0.0.1:", "127.0.0.1:0", "127.0.0.1:65536", ":11111",
                                    "127.0.0.1:11111x", "::1:11111", "host name:1", "127.0.0.1:-5"])
def test_bad_host_port_is_refused_naming_the_flag(target):
    with pytest.raises(ValueError, match=r"^--livelink-udp .*expected HOST:PORT"):
        L.parse_target(target)


def test_good_host_ports_parse():
    assert [L.parse_target(t) for t in ("127.0.0.1:11111", "[::1]:7000", "unreal-box.local:1")] == [
        ("127.0.0.1", 11111), ("::1", 7000), ("unreal-box.local", 1)]


def test_cli_bad_host_port_is_one_line(checkpoint, speech, tmp_path):  # noqa: F811
    proc = a2f(tmp_path, "infer", str(speech), "--checkpoint", str(checkpoint), "--stream", "--livelink-udp", "localhost")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()] and "--livelink-udp 'localhost'" in proc.stderr


@pytest.fixture(scope="module")
def toy_checkpoint(tmp_path_factory):
    """A tiny model of a rig with no ARKit channel."""
    from capture.rigs import make
    from tests.training.conftest import write_tiny_shards

    root = tmp_path_factory.mktemp("toy")
    rig = make("toy4", ["lip_a", "lip_b", "brow_c", "lid_d"])
    shards = write_tiny_shards(root / "shards", subsets=("T1",), rig=rig)
    a2f(root, "train", "--shards", str(shards), "--out", str(root / "m"), "--model", "bilstm_attn", "--hidden", "8",
        "--subsets", "T1", "--epochs", "1", "--threads", "1", "--max-runs", "2", check=True, timeout=300)
    return root / "m" / "best.pt"


def test_rig_without_arkit_channels_is_refused_in_one_line(toy_checkpoint, speech, tmp_path):  # noqa: F811
    rx = Receiver()
    proc = a2f(tmp_path, "infer", str(speech), "--checkpoint", str(toy_checkpoint), "--stream", "--livelink-udp",
               f"127.0.0.1:{rx.port}")
    assert rx.close() == []  # refused before anything is sent
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == "a2f: error: rig toy4 shares no channel with ARKit's 52: use --format csv or json"


def test_mic_without_portaudio_is_one_line(checkpoint, tmp_path):  # noqa: F811
    try:
        import sounddevice  # noqa: F401
        pytest.skip("PortAudio is installed here")
    except OSError:
        pass
    proc = a2f(tmp_path, "infer", "--mic", "--checkpoint", str(checkpoint), "--stream", "--livelink-udp", "127.0.0.1:9")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "--mic needs the sounddevice package and PortAudio" in proc.stderr


def test_streamer_flush_in_pieces_equals_one_flush(checkpoint, speech, one_thread):  # noqa: F811
    """Streamer.push(limit=): the window's future flushed two frames at a time, as the sender does, gives the same frames."""
    animator = Animator.load(checkpoint)
    audio = load_audio_44k(speech)[:44100 * 2]
    whole, pieces = Streamer(animator), Streamer(animator)
    a = [whole.push(audio, final=True)]
    b = [pieces.push(audio, final=True, limit=2)]
    while len(part := pieces.push(audio[:0], final=True, limit=2)):
        b.append(part)
    assert len(b) == 30 and all(len(p) == 2 for p in b)  # 2 s: 60 frames, two at a time
    assert np.abs(np.concatenate(a) - np.concatenate(b)).max() < 1e-4  # 0-100 units: float32 sums batched differently
