"""Streaming a short-lookahead model (window_future, few deltas) and `--mic` paced by the sound card's samples: the
lead follows the model's real reach, the values stay `a2f infer --format livelink`'s, and the microphone's rows
follow the samples the card delivered, not the host clock it drifts from (a virtual clock or recorded times: no
wall-clock figures are asserted)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from capture.file_audio import FileInputStream
from capture.rigs import builtin
from dataset.features.mfcc import FeatureParams
from tests.conftest import a2f
from training import livelink_stream as L
from training.infer import Animator, Streamer, infer_offline, load_audio_44k
from training.models.nets import build

pytest.importorskip("pylivelinkface")  # the dev extra's independent protocol peer

from .test_infer import ARGS, checkpoint, speech  # noqa: E402,F401  (module fixtures: a tiny trained model, 6 s of speech)
from .test_livelink_stream import CHUNK, Receiver, decoded, livelink_csv, one_thread  # noqa: E402,F401

R = 44100


@pytest.fixture(scope="module")
def low_checkpoint(tmp_path_factory):
    """A tiny model trained by `a2f train` under a profile declaring window_future: 0."""
    from tests.training.conftest import write_tiny_shards

    root = tmp_path_factory.mktemp("low")
    (root / "params.yaml").write_text("train: {profile: low, profiles: {low: {window_future: 0}}}\n")
    shards = write_tiny_shards(root / "shards")
    a2f(root, "train", "--shards", str(shards), "--out", str(root / "m"), *ARGS, check=True, timeout=300)
    return root / "m" / "best.pt"


def test_future_0_model_streams_with_a_shorter_lead_equal_to_format_livelink(low_checkpoint, checkpoint, speech,  # noqa: F811
                                                                             tmp_path, one_thread):
    out = tmp_path / "anim.csv"
    a2f(tmp_path, "infer", str(speech), "--checkpoint", str(low_checkpoint), "-o", str(out), "--format", "livelink",
        check=True)
    low, centred = Animator.load(low_checkpoint), Animator.load(checkpoint)
    rx, clock, s = Receiver(), L.VirtualClock(), Streamer(low)
    lead = L.lead_s(s, CHUNK, 0.02)
    log = L.stream(s, L.FileAudio(load_audio_44k(speech), clock, CHUNK), L.Sender("127.0.0.1", rx.port), clock, lead)
    times, values, _ = decoded(rx.close())
    reference = livelink_csv(out)
    assert low.future == 0 and s.lookahead_frames == 4  # the deltas' 4 frames; the window's own frame is its last
    assert lead == pytest.approx(5 * 1470 / R + 1 / 60 + CHUNK / R + 0.02)  # 4 frames of deltas, the analysis window
    assert lead < L.lead_s(Streamer(centred), CHUNK, 0.02) - 1.0  # the centred window's 31 frames of future are gone
    assert np.array_equal(times, np.arange(len(reference)) / 60) and log.errors == 0
    assert np.abs(values - reference).max() < 1e-6


def untrained(future: int | None, deltas: int) -> Animator:
    """An untrained attention BiLSTM on ARKit's 52 reading MFCCs with `deltas`, `future` frames after the frame."""
    torch.manual_seed(0)
    p, rig = FeatureParams(deltas=deltas), builtin("arkit52")
    net = build("bilstm_attn", p.dim, 8, rig.width, window=p.window_frames, future=future).eval()
    return Animator(net, torch.zeros(p.dim), torch.ones(p.dim), p, "bilstm_attn", rig, future=future)


@pytest.mark.parametrize("future,deltas,lookahead", [(0, 0, 0), (2, 0, 2), (0, 1, 4), (None, 2, 35)])
def test_streamed_frames_equal_offline_with_a_lookahead_of_the_models_reach(speech, future, deltas, lookahead):  # noqa: F811
    a = untrained(future, deltas)
    audio = load_audio_44k(speech)[:R * 3]
    s = Streamer(a)
    parts = [s.push(audio[i:i + 441], final=i + 441 >= len(audio)) for i in range(0, len(audio), 441)]
    assert s.lookahead_frames == lookahead  # window future + deltas' reach: only the analysis window's own frame beyond
    assert np.abs(np.concatenate([p for p in parts if len(p)]) - infer_offline(a, audio)).max() < 1e-3  # 0-100 units


def test_a_frame_is_emitted_once_its_analysis_window_has_arrived(speech):  # noqa: F811
    """Frame k's analysis window ends at sample 1470 (k + 1); its spectrum's frame reads 578 samples further, which the
    window weighs 0: the frame is out without waiting for them."""
    s, audio = Streamer(untrained(0, 0)), load_audio_44k(speech)
    assert len(s.push(audio[:1470 * 10 - 1])) == 9  # frames 0-8; frame 9 lacks its last sample
    assert len(s.push(audio[1470 * 10 - 1:1470 * 10])) == 1  # that sample: frame 9


class Card:
    """sounddevice.InputStream's callback contract driven by hand: blocks handed over at times the test chooses."""

    def __init__(self, samplerate: int, channels: int, dtype: str, callback, **_) -> None:
        self.callback = callback

    def start(self) -> None:
        """Nothing to start."""

    def stop(self) -> None:
        """Nothing to stop."""


class HandClock(L.Clock):
    """A clock that reads what the test set."""

    def __init__(self) -> None:
        super().__init__()
        self.t = 100.0

    def now(self) -> float:
        """The time set."""
        return self.t


def test_the_microphones_clock_is_the_cards_200_ppm_from_the_hosts():
    clock, block = HandClock(), 1024
    source = L.MicAudio(Card, clock, blocksize=block)
    card = 1 + 200e-6  # 44100 x (1 + 200e-6) samples a host second
    data = np.zeros((block, 1), np.float32)
    start = clock.t
    for i in range(1, 26_000):  # ten minutes
        clock.t = start + i * block / (R * card)
        source.stream.callback(data, block, None, None)
        source.blocks.get_nowait()
    n = source.delivered()
    assert n == 25_999 * block
    assert source.host_time(n / R) == pytest.approx(clock.t, abs=1e-9)  # its last sample: when it came
    late = source.host_time((n - 5000) / R)  # a sample 5000 back: on its way from the block before it to it
    assert clock.t - 5 * block / (R * card) <= late <= clock.t - 4 * block / (R * card)
    host = source.t0 + n / R  # what the host clock from the first block would say
    assert host - clock.t == pytest.approx((n - block) / R * (1 - 1 / card)) and host - clock.t > 0.11  # 120 ms off
    assert source.host_time((n + block) / R) == pytest.approx(clock.t + block / R)  # one block on: the host clock
    assert source.host_time((n + block + 1) / R) == float("inf")  # further waits for the card's samples


@pytest.mark.parametrize("drift", [0.05, -0.05])
def test_mic_rows_follow_the_cards_samples_not_the_host_clock(speech, tmp_path, drift, one_thread):  # noqa: F811
    """The file-backed card 5 % fast or slow (a drift a test can see in 6 s): every row is due when the samples it
    needs have come, within a block; paced by the host clock they would be 5 % x the elapsed time off."""
    import soundfile as sf

    wav, block = tmp_path / "speech.wav", 1024
    sf.write(wav, load_audio_44k(speech), R, subtype="FLOAT")
    a = untrained(0, 0)
    rx, clock, s = Receiver(), L.Clock(speed=2.0), Streamer(a)
    source = L.MicAudio(FileInputStream(wav, clock.now, block=block, drift=drift), clock)
    lead = L.lead_s(s, block, 0.05)
    log = L.stream(s, source, L.Sender("127.0.0.1", rx.port), clock, lead)
    source.close()
    rx.close()
    assert log.rows == list(range(359))  # 6 s: every row, in order
    got, at = np.array(source.arrivals).T
    rows, due, samples = np.array(log.rows), np.array(log.due), np.array(log.samples)
    need = rows * 735 + round(L.lead_s(s, 0, 0) * R)  # the last sample a row's frames read (an odd row's: the next's)
    within = need <= got[-1]  # the rest read past the take's end (zeros, as offline), flushed once it ended
    assert within.sum() > 350 and np.all(samples[within] >= need[within])  # no row left before its samples had come
    target = (rows / 60 + lead) * R  # samples the card has delivered when a row is due: its needs, a block, the margin
    live = target <= got[-1]  # the rest come due after the card's last sample, on the host clock
    delivered = got[np.searchsorted(at, due[live], side="right") - 1]  # what the card had delivered by each due time
    assert live.sum() > 300 and np.all(np.abs(delivered - target[live]) <= block)
    host = np.searchsorted(at, source.t0 + rows[live] / 60 + lead, side="right") - 1  # due on the host clock instead
    assert np.abs(got[host] - target[live]).max() > 5 * block
