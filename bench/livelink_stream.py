"""Live Link streaming out (`a2f infer --stream --livelink-udp`): pacing and latency, 60 s of speech played in real time.

Usage: python bench/livelink_stream.py [--seconds 60] [--hidden 32,256] [--out bench/results/livelink_stream.json]

For each hidden size an attention BiLSTM of that shape (untrained weights: the timing does not depend on them) on
the ARKit rig streams eSpeak speech, played in real time in 10 ms chunks, to a receiver thread on 127.0.0.1 that
decodes every packet, exactly as the CLI does (one torch thread, the margin measured on a throwaway stream).
Figures: packets a second and the jitter of their intervals; two latencies: the processing latency, from a chunk
coming in (played) to the rows it completes leaving (latency_*), and the end-to-end latency, from a row's own audio
playing to its packet leaving (end_to_end_*; own_audio_to_sent_median_ms in runs before it was named), which the lead
bounds below: the model's lookahead (the centred window's future, 1.2 s) plus a frame, a chunk and the margin;
frames received in order.
Also one window's network time at 1 and 2 torch threads, the reason the stream runs one.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from capture import livelink_proto as P  # noqa: E402
from capture.rigs import builtin  # noqa: E402
from dataset.features.mfcc import FeatureParams  # noqa: E402
from dataset.rates import SAMPLE_RATE  # noqa: E402
from training import livelink_stream as L  # noqa: E402
from training.infer import Animator, Streamer  # noqa: E402
from training.models.nets import build  # noqa: E402

CHUNK = int(L.CHUNK_MS / 1000 * SAMPLE_RATE)


def speech(seconds: float) -> np.ndarray:
    """`seconds` of eSpeak sentences at 44.1 kHz, repeated."""
    import soxr

    from capture.sim.speech import Espeak, Voice

    utt = Espeak().synth("The quick brown fox jumps over the lazy dog, then rests by the river bank. "
                         "She sells sea shells by the sea shore, and the shells she sells are surely seashells.", Voice())
    audio = soxr.resample(utt.audio.astype(np.float32) / 32768, utt.rate, SAMPLE_RATE)
    n = int(seconds * SAMPLE_RATE) // 1470 * 1470
    return np.resize(audio, n).astype(np.float32)


def animator(hidden: int) -> Animator:
    """An untrained attention BiLSTM of `hidden` on ARKit's 52."""
    torch.manual_seed(0)
    rig, params = builtin("arkit52"), FeatureParams()
    net = build("bilstm_attn", params.dim, hidden, rig.width, 0.0, params.window_frames).eval()
    return Animator(net, torch.zeros(params.dim), torch.ones(params.dim), params, "bilstm_attn", rig)


def window_ms(a: Animator, threads: int, repeat: int) -> float:
    """Median milliseconds of the network on one window at `threads` torch threads (after 3 to warm up)."""
    torch.set_num_threads(threads)
    x = torch.randn(1, a.params.window_frames, a.params.dim)
    times = []
    for _ in range(3 + repeat):
        t0 = time.perf_counter()
        a.run(x)
        times.append(time.perf_counter() - t0)
    return 1000 * float(np.median(times[3:]))


class Receiver(threading.Thread):
    """Decodes every datagram on a 127.0.0.1 port, keeping its frame number and arrival time."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.frames: list[int] = []
        self.arrived: list[float] = []
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                continue
            self.arrived.append(time.monotonic())
            self.frames.append(P.decode(data).frame)


@dataclass
class Played:
    """One real-time stream to a Receiver: the stream's log, the receiver, the audio source and the pacing used."""

    log: L.StreamLog
    rx: Receiver
    source: L.FileAudio
    streamer: Streamer
    margin: float
    lead: float


def play(a: Animator, audio: np.ndarray) -> Played:
    """Stream `audio` in real time from `a` to a Receiver on 127.0.0.1 along the CLI's path (one torch thread)."""
    torch.set_num_threads(1)  # as the CLI streams
    rx = Receiver()
    rx.start()
    clock, s = L.Clock(), Streamer(a)
    margin = L.margin_s(a, CHUNK)
    lead = L.lead_s(s, CHUNK, margin)
    source = L.FileAudio(audio, clock, CHUNK)
    log = L.stream(s, source, L.Sender("127.0.0.1", rx.port), clock, lead)
    time.sleep(0.3)
    rx.stop.set()
    rx.join()
    return Played(log, rx, source, s, margin, lead)


def one(hidden: int, audio: np.ndarray) -> dict:
    """Stream `audio` in real time with a model of `hidden`; its figures."""
    a = animator(hidden)
    threads = {f"window_ms_{t}_threads": round(window_ms(a, t, r), 3) for t, r in ((2, 5), (1, 20))}
    run = play(a, audio)
    log, rx, source, s, margin, lead = run.log, run.rx, run.source, run.streamer, run.margin, run.lead
    f = L.figures(log)
    sent = np.asarray(log.sent)
    gaps = 1000 * np.diff(sent)
    own = 1000 * (sent - source.t0 - np.asarray(log.rows) / L.FPS)  # from a row's own audio time to it leaving
    push = 1000 * np.asarray(log.push_s)
    return {"hidden": hidden, "frames_sent": f.frames, "frames_received": len(rx.frames),
            "received_in_order": rx.frames == log.rows, "duration_s": round(f.duration_s, 3), "fps": round(f.fps, 3),
            "jitter_ms": round(f.jitter_ms, 3), "interval_p1_ms": round(float(np.percentile(gaps, 1)), 3),
            "interval_p99_ms": round(float(np.percentile(gaps, 99)), 3),
            "arrival_jitter_ms": round(1000 * float(np.diff(rx.arrived).std()), 3),
            "late_rows": int(np.sum(sent - np.asarray(log.due) > 0.001)), "late_max_ms": round(f.late_max_ms, 3),
            "latency_median_ms": round(f.latency_median_ms, 2), "latency_p99_ms": round(f.latency_p99_ms, 2),
            "lookahead_s": round(s.lookahead_frames / L.FPS_IN, 3), "margin_ms": round(1000 * margin, 2),
            "lead_ms": round(1000 * lead, 2), "own_audio_to_sent_median_ms": round(float(np.median(own)), 1),
            "end_to_end_median_ms": round(f.end_to_end_median_ms, 1),
            "end_to_end_p99_ms": round(f.end_to_end_p99_ms, 1),
            "push_median_ms": round(float(np.median(push)), 3), "push_p99_ms": round(float(np.percentile(push, 99)), 3),
            "send_errors": f.errors, **threads}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--hidden", default="32,256")
    ap.add_argument("--out", type=Path, default=Path("bench/results/livelink_stream.json"))
    args = ap.parse_args()
    audio = speech(args.seconds)
    rows = []
    for hidden in (int(h) for h in args.hidden.split(",")):
        load = os.getloadavg()[0]
        r = one(hidden, audio) | {"load_avg_1min_before": round(load, 2)}
        print(json.dumps(r), flush=True)
        rows.append(r)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    doc = {"command": "python bench/livelink_stream.py", "audio_s": round(len(audio) / SAMPLE_RATE, 3),
           "chunk_ms": L.CHUNK_MS, "model": "bilstm_attn, untrained weights", "cpus": os.cpu_count(),
           "torch": torch.__version__, "commit": commit, "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
