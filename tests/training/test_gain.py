"""Post-hoc output gains: the spread restoration (`motion`) on a whole take's prediction, and where it applies."""

from __future__ import annotations

import numpy as np
import pytest

from dag.errors import InputError
from tests.training.conftest import write_tiny_shards
from training.gain import restore_spread, spread
from training.trainer import motion_target


def _timid(n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """A prediction (0-1) whose three channels move at a third, a half and all of `truth_std`, and that std."""
    t = np.arange(n)[:, None]
    truth_std = np.array([0.09, 0.06, 0.03])
    wave = np.sin(t / 7.0) * np.sqrt(2)  # unit std
    pred = 0.4 + wave * truth_std * np.array([1 / 3, 1 / 2, 1.0])
    return pred.astype(np.float32), truth_std


def test_restoration_brings_each_channel_to_the_target_spread_around_its_own_mean():
    pred, truth_std = _timid()
    out = restore_spread(pred, truth_std, 0.7)
    got = out.std(axis=0) / truth_std
    assert got[:2] == pytest.approx([0.7, 0.7], abs=0.01)  # the timid channels raised to 0.7 of the truth's spread
    assert got[2] == pytest.approx(1.0, abs=0.01)  # one that already moves more is never shrunk
    assert out.mean(axis=0) == pytest.approx(pred.mean(axis=0), abs=1e-5)  # around the take's own mean
    assert np.corrcoef(out[:, 0], pred[:, 0])[0, 1] > 0.9999  # a scaling: the timing is the network's


def test_restoration_is_bounded_and_leaves_still_channels_and_zero_target_alone():
    pred, truth_std = _timid()
    pred[:, 1] = 0.25  # a channel that does not move keeps gain 1
    out = restore_spread(pred, truth_std * 100, 1.0)  # a target far beyond reach: gain at most MAX_GAIN, clipped to 0-1
    assert out[:, 0].std() == pytest.approx(4.0 * pred[:, 0].std(), rel=1e-3)
    assert (out[:, 1] == 0.25).all() and out.min() >= 0 and out.max() <= 1
    assert restore_spread(pred, truth_std, 0.0) is pred


def test_statistics_come_from_the_frames_given():
    pred, truth_std = _timid()
    frames = np.zeros(len(pred), bool)
    frames[:200] = True
    pred[200:] = 0.95  # rows outside `frames` (invalid frames) weigh nothing
    ref = restore_spread(pred[:200].copy(), truth_std, 0.7)
    assert restore_spread(pred, truth_std, 0.7, frames)[:200] == pytest.approx(ref, abs=1e-6)
    mask = np.ones_like(pred, bool)
    mask[200:] = False
    assert spread(pred, mask) == pytest.approx(pred[:200].std(axis=0), abs=1e-6)


@pytest.mark.parametrize("bad", [-0.1, 2.5, "0.7", True, None])
def test_motion_setting_out_of_range_is_one_line(bad):
    with pytest.raises(InputError, match=r"^params.yaml: train motion: .* is not a number from 0 \(off\) to 2") as e:
        motion_target(bad)
    assert "\n" not in str(e.value)


def test_evaluate_scores_the_restored_prediction_and_the_checkpoint_records_the_spread(tmp_path):
    from training.evaluate import evaluate, load_model
    from training.infer import Animator
    from training.stage import fit_item
    from training.trainer import truth_spread
    from dataset.shards.loader import load_takes

    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",))
    base = {"epochs": 1, "lr": 0.003, "batch_runs": 2, "run_length": 10, "threads": 1, "max_runs_per_epoch": 4}
    for name, extra in (("off", {}), ("on", {"motion": 0.7})):
        out = tmp_path / name / "F" / "bilstm_attn_8"
        out.mkdir(parents=True)
        fit_item("F/bilstm_attn_8", shards, out, {**base, **extra}, log=lambda s: None)
    on = Animator.load(tmp_path / "on" / "F" / "bilstm_attn_8" / "best.pt")
    train = load_takes(shards, ["F1"], "train")  # the takes it trained on (no refit here)
    assert on.motion == 0.7 and on.truth_std == pytest.approx(truth_spread(train), abs=1e-6)
    test = load_takes(shards, ["F1"], "test")
    raw = load_model(tmp_path / "off" / "F" / "bilstm_attn_8", on.rig).predict(test)[0]
    got = load_model(tmp_path / "on" / "F" / "bilstm_attn_8", on.rig).predict(test)[0]
    assert got == pytest.approx(restore_spread(raw, on.truth_std, 0.7), abs=1e-6)  # same weights, restored
    assert evaluate(shards, tmp_path / "on")[0]["models"]["bilstm_attn_8"] != evaluate(shards, tmp_path / "off")[0]["models"]["bilstm_attn_8"]


def test_folds_score_what_ships_after_the_restoration(tmp_path):
    from dataset.shards.loader import load_takes
    from training.crossval import cross_validate
    from training.trainer import TrainConfig, rmse, truth_spread

    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",))
    takes = load_takes(shards, ["F1"], "train") + load_takes(shards, ["F1"], "validation")
    folds = [[takes[0].take], [takes[1].take, takes[2].take]]
    cfg = TrainConfig(hidden=8, epochs=1, lr=0.003, batch_runs=2, run_length=10, threads=1, max_runs_per_epoch=4, window=16)
    raw, restored = {}, {}
    plain = cross_validate(cfg, takes, folds, keep=raw)
    moved = cross_validate(TrainConfig(**{**cfg.__dict__, "motion": 0.7}), takes, folds, keep=restored)
    by = {t.take: t for t in takes}
    for fold, score in zip(folds, moved["folds"]):
        spread_ = truth_spread([t for t in takes if t.take not in fold])
        want = [restore_spread(np.clip(raw[t], 0, 1), spread_, 0.7) for t in fold]
        assert [restored[t] for t in fold] == [pytest.approx(w, abs=1e-6) for w in want]
        assert score["rmse"] == pytest.approx(rmse(want, [by[t] for t in fold]), abs=1e-6)
    assert moved["folds"] != plain["folds"]


def test_offline_inference_restores_the_whole_recording_and_streaming_says_it_does_not(tmp_path):
    import soundfile as sf

    from capture.sim.speech import Espeak, Voice
    from tests.conftest import a2f
    from training.infer import Animator, Streamer, infer_offline, load_audio_44k

    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",))
    (tmp_path / "params.yaml").write_text("train: {profile: p, profiles: {p: {motion: 0.7, window: 16}}}\n")
    a2f(tmp_path, "train", "--shards", str(shards), "--out", str(tmp_path / "m"), "--model", "bilstm_attn", "--hidden", "8",
        "--subsets", "F1", "--epochs", "1", "--threads", "1", "--max-runs", "4", check=True, timeout=300)
    utt = Espeak().synth("Then rests by the river bank.", Voice())
    sf.write(tmp_path / "s.wav", utt.audio, utt.rate, subtype="PCM_16")
    animator = Animator.load(tmp_path / "m" / "best.pt")
    audio = load_audio_44k(tmp_path / "s.wav")
    s = Streamer(animator)
    streamed = np.concatenate([p for p in (s.push(audio, final=True),) if len(p)])
    offline = infer_offline(animator, audio)
    assert animator.motion == 0.7
    assert offline / 100 == pytest.approx(restore_spread(streamed / 100, animator.truth_std, 0.7), abs=1e-5)
    out = a2f(tmp_path, "infer", str(tmp_path / "s.wav"), "--checkpoint", str(tmp_path / "m" / "best.pt"), "--stream",
              "-o", str(tmp_path / "a.csv"), check=True, timeout=300)
    assert "only offline inference applies it" in out.stdout


def test_an_onnx_export_carries_the_restoration_it_leaves_out(tmp_path):
    import json

    import onnx

    from tests.conftest import a2f
    from training.export import export

    shards = write_tiny_shards(tmp_path / "shards", subsets=("F1",))
    for name, motion in (("on", 0.7), ("off", 0.0)):
        ws = tmp_path / name
        ws.mkdir()
        (ws / "params.yaml").write_text(f"train: {{profile: p, profiles: {{p: {{motion: {motion}, window: 16}}}}}}\n")
        a2f(ws, "train", "--shards", str(shards), "--out", str(ws / "m"), "--model", "bilstm_attn", "--hidden", "8",
            "--subsets", "F1", "--epochs", "1", "--threads", "1", "--max-runs", "4", check=True, timeout=300)
        export(ws / "m" / "best.pt", ws / "m.onnx")
    meta = {name: {p.key: p.value for p in onnx.load(str(tmp_path / name / "m.onnx")).metadata_props} for name in ("on", "off")}
    carried = json.loads(meta["on"]["a2f.motion"])
    assert carried["target"] == 0.7 and len(carried["truth_std"]) == 51 and "a2f.motion" not in meta["off"]
