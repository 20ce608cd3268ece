"""Tempo copies (training/tempo.py and the profile's `tempo`): slower or faster copies of the training takes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dag.errors import InputError
from dataset.features.mfcc import FeatureParams, mfcc
from dataset.rates import SAMPLE_RATE, SAMPLES_PER_FRAME
from dataset.shards.loader import TakeArrays
from training import tempo


def _voice(frames: int) -> np.ndarray:
    """A voiced sound whose pitch and loudness glide slowly (harmonics of 120-240 Hz)."""
    t = np.arange(frames * SAMPLES_PER_FRAME) / SAMPLE_RATE
    phase = 2 * np.pi * np.cumsum(180 + 60 * np.sin(2 * np.pi * 0.7 * t)) / SAMPLE_RATE
    y = sum(np.sin(k * phase) / k for k in range(1, 12)) * (0.6 + 0.4 * np.sin(2 * np.pi * 1.3 * t))
    return (0.2 * y).astype(np.float32)


def test_a_copys_deltas_are_those_of_the_slower_speech():
    # playing speech 1.1x as long is sampling its spectra 1.1x as densely: the features at hop 1470 / 1.1
    n, factor, p = 120, 1.1, FeatureParams()
    audio = _voice(n)
    take = TakeArrays("S/a", "S", mfcc(audio, n, p), np.zeros((n, 2), np.float32), np.ones((n, 2), bool), np.ones(n, bool))
    copy = tempo.stretched(take, factor, tempo.derivative_orders(p.dim, p.n_mfcc, p.deltas))
    slower = mfcc(audio, len(copy.valid), replace(p, hop_length=round(SAMPLES_PER_FRAME / factor)))
    assert copy.take == "S/a@1.1" and len(copy.valid) == 131  # floor(119 x 1.1) + 1
    inner = slice(10, len(copy.valid) - 10)  # away from the ends, where the deltas fit their polynomials
    for order in (1, 2):
        cols = slice(order * p.n_mfcc, (order + 1) * p.n_mfcc)
        truth = slower[inner, cols]
        scaled = np.sqrt(np.mean((copy.features[inner, cols] - truth) ** 2))
        unscaled = np.sqrt(np.mean((copy.features[inner, cols] * factor ** order - truth) ** 2))
        assert scaled < 0.75 * unscaled, order  # the rescaled deltas are nearer the slower speech's own
    coeffs = slice(0, p.n_mfcc)
    assert np.sqrt(np.mean((copy.features[inner, coeffs] - slower[inner, coeffs]) ** 2)) < 0.02 * slower[:, coeffs].std()


def test_a_copy_interpolates_targets_and_keeps_a_frame_only_where_both_neighbours_hold():
    n = 10
    targets = np.arange(n, dtype=np.float32)[:, None] * np.array([[10.0, 0.0]], np.float32)
    valid, mask = np.ones(n, bool), np.ones((n, 2), bool)
    valid[5] = False
    mask[2, 1] = False
    take = TakeArrays("S/a", "S", np.zeros((n, 3), np.float32), targets, mask, valid)
    copy = tempo.stretched(take, 2.0, tempo.derivative_orders(3, None, 0))
    assert len(copy.valid) == 19  # frames 0, 0.5, ..., 9 of the take: none past its last
    assert np.allclose(copy.targets[:, 0], 5.0 * np.arange(19))  # frame k of the copy: frame k / 2 of the take
    assert not copy.valid[[9, 10, 11]].any() and copy.valid[[8, 12]].all()  # 4.5, 5 and 5.5 touch frame 5
    assert not copy.mask[[3, 4, 5], 1].any() and copy.mask[[2, 6], 1].all() and copy.mask[:, 0].all()


def test_a_faster_copy_is_shorter_and_its_deltas_grow():
    n = 21
    ramp = np.arange(n, dtype=np.float32)[:, None]
    take = TakeArrays("S/a", "S", np.hstack([ramp, np.ones((n, 1), np.float32)]), np.zeros((n, 1), np.float32),
                      np.ones((n, 1), bool), np.ones(n, bool))
    copy = tempo.stretched(take, 0.5, tempo.derivative_orders(2, 1, 1))
    assert len(copy.valid) == 11 and np.allclose(copy.features[:, 0], 2.0 * np.arange(11))
    assert np.allclose(copy.features[:, 1], 2.0)  # a delta of 1 per frame is 2 per frame played twice as fast


def test_lpc_rows_stretch_as_their_sub_frames():
    # FACEGOOD's LPC: each frame's row is 4 sub-frames in time order; sub-frame j holds the value j
    n, sub = 6, 4
    rows = np.repeat(np.arange(n * sub, dtype=np.float32)[:, None], 2, axis=1).reshape(n, sub * 2)
    take = TakeArrays("S/a", "S", rows, np.zeros((n, 1), np.float32), np.ones((n, 1), bool), np.ones(n, bool),
                      lpc=rows)
    copy = tempo.stretched(take, 2.0, tempo.derivative_orders(8, None, 0), sub)
    got = copy.features.reshape(-1, 2)[:, 0]
    assert np.allclose(got[:40], np.arange(40) / 2.0)  # sub-frame j of the copy: sub-frame j / 2 of the take
    assert copy.lpc is None  # a copy carries only what the network reads


@pytest.mark.parametrize("value, says", [
    ("fast", "expected a list of factors"), ([0.9, "x"], "expected a list"), ([0.9, True], "expected a list"),
    ([3.0], "between 0.5 and 2.0"), ([1.0], "other than 1"), ([1.0001], "other than 1"), ([0.9, 0.9], "repeats a factor"),
    ([0.9, 0.9004], "repeats a factor"), ([float("nan")], "between"),
])
def test_a_bad_tempo_is_one_line_naming_the_setting(value, says):
    with pytest.raises(InputError, match=f"tempo: .*{says}"):
        tempo.factors(value)


def test_no_tempo_is_none_and_a_list_becomes_a_tuple():
    from training.trainer import config

    assert tempo.factors(None) is None and tempo.factors([]) is None
    assert config("bilstm_attn", 8, {"tempo": [1.1, 0.9]}).tempo == (0.9, 1.1)  # in order: one run key per set


def test_a_layout_that_does_not_cover_the_features_is_refused():
    with pytest.raises(InputError, match="40 feature columns are not 13 MFCCs with 2"):
        tempo.derivative_orders(40, 13, 2)


def _tiny(**extra):
    from training.trainer import TrainConfig

    return TrainConfig(**{"model": "bilstm_attn", "hidden": 8, "epochs": 2, "lr": 0.003, "threads": 1, "window": 16, **extra})


def test_tempo_trains_on_copies_at_as_many_steps_per_epoch(tiny_shards, tmp_path):
    from dataset.shards.loader import ContiguousRuns, load_takes
    from training.trainer import run_count, train

    takes = load_takes(tiny_shards, subsets=["F1"], split="train")
    copies = tempo.copies(takes, (0.9, 1.1), tempo.derivative_orders(39, 13, 2))
    runs = ContiguousRuns(takes + copies, run_length=25, window=16, per_epoch=run_count(takes, 25))
    drawn = [ti for epoch in range(3) for ti, _ in (runs.set_epoch(epoch) or runs.runs())]
    assert len(drawn) == 3 * run_count(takes, 25) and len(list(runs)) == run_count(takes, 25)
    assert {ti >= len(takes) for ti in drawn} == {True, False}  # each epoch draws on takes and copies alike
    val = load_takes(tiny_shards, subsets=["F1"], split="validation")
    logs: list[str] = []
    plain = train(_tiny(), takes, val, tmp_path / "plain", log=lambda _m: None)
    faster = train(_tiny(tempo=(0.9, 1.1)), takes, val, tmp_path / "tempo", log=logs.append,
                   meta={"features": {"n_mfcc": 13, "deltas": 2}})
    assert faster["weights_sha"] != plain["weights_sha"]
    assert any("tempo copies at 0.9x, 1.1x: 4 more takes" in line for line in logs)


def test_a_run_with_tempo_resumes_to_the_uninterrupted_weights(tiny_shards, tmp_path):
    from dataset.shards.loader import load_takes
    from training import checkpoint as ckpt
    from training.trainer import config, train

    takes = load_takes(tiny_shards, subsets=["F1"], split="train")
    cfg = config("bilstm_attn", 8, {"epochs": 3, "lr": 0.003, "threads": 1, "window": 16, "tempo": [0.9, 1.1]})
    straight = train(cfg, takes, [], tmp_path / "straight", log=lambda _m: None, keep_last=True)
    out = tmp_path / "killed"
    train(cfg, takes, [], out, log=lambda _m: None, keep_last=True, stop_after_epochs=1)
    assert ckpt.load(out / "last.pt")["config"]["tempo"] == (0.9, 1.1)
    logs: list[str] = []
    resumed = train(cfg, takes, [], out, log=logs.append, keep_last=True)
    assert any("resumed from" in line for line in logs) and resumed["weights_sha"] == straight["weights_sha"]
    with pytest.raises(ckpt.CheckpointError, match="trained with other settings"):  # other tempi: not this run's
        train(replace(cfg, tempo=(0.8, 1.2), epochs=4), takes, [], out, log=lambda _m: None, keep_last=True)


def test_a_checkpoint_without_tempo_records_no_tempo(tiny_shards, tmp_path):
    from dataset.shards.loader import load_takes
    from training import checkpoint as ckpt
    from training.trainer import train

    takes = load_takes(tiny_shards, subsets=["F1"], split="train")
    train(_tiny(epochs=1), takes, [], tmp_path, log=lambda _m: None, keep_last=True)
    assert "tempo" not in ckpt.load(tmp_path / "last.pt")["config"]  # models trained before tempo keep their bytes
