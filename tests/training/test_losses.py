"""Loss values on hand-computed cases."""

from __future__ import annotations

import math

import torch

from training.losses import masked_huber, smoothness, spread, total_loss, velocity


def test_huber_is_quadratic_below_delta_and_linear_above():
    pred = torch.tensor([[0.5, 3.0]])
    target = torch.tensor([[0.0, 0.0]])
    mask = torch.tensor([[True, True]])
    # 0.5 * 0.5^2 = 0.125 ; |3| - 0.5 = 2.5 ; mean over two channels = 1.3125
    assert math.isclose(float(masked_huber(pred, target, mask)), 1.3125, rel_tol=1e-6)


def test_masked_channels_are_ignored():
    pred = torch.tensor([[0.2, 0.9, 0.4]])
    target = torch.tensor([[0.0, 0.0, 0.4]])
    mask = torch.tensor([[True, False, True]])
    # only channels 0 and 2: (0.5 * 0.04 + 0) / 2 = 0.01; channel 1's large error does not count
    assert math.isclose(float(masked_huber(pred, target, mask)), 0.01, rel_tol=1e-6)
    pred2 = pred.clone()
    pred2[0, 1] = -5.0
    assert float(masked_huber(pred2, target, mask)) == float(masked_huber(pred, target, mask))


def test_smoothness_is_cosine_distance_between_adjacent_frames():
    # frames (1,0) -> (0,1) -> (0,1): distances 1 - 0 = 1 and 1 - 1 = 0: mean 0.5
    pred = torch.tensor([[[1.0, 0.0], [0.0, 1.0], [0.0, 2.0]]])
    assert math.isclose(float(smoothness(pred)), 0.5, rel_tol=1e-6)
    still = torch.tensor([[[0.3, 0.4], [0.3, 0.4]]])
    assert float(smoothness(still)) < 1e-6


def test_total_loss_weights_the_smooth_term_and_skips_invalid_frames():
    pred = torch.tensor([[[1.0, 0.0], [0.0, 1.0]]])
    target = torch.tensor([[[1.0, 0.0], [9.0, 9.0]]])
    mask = torch.ones(1, 2, 2, dtype=torch.bool)
    valid = torch.tensor([[True, False]])  # the second frame's targets are not used
    total, target_term, smooth_term = total_loss(pred, target, mask, valid, w2=0.25)
    assert float(target_term) == 0.0 and math.isclose(float(smooth_term), 1.0, rel_tol=1e-6)
    assert math.isclose(float(total), 0.25, rel_tol=1e-6)


def test_velocity_compares_frame_to_frame_changes_over_pairs_both_recorded():
    # truth rises 0.0 -> 0.1 -> 0.1; the prediction stays at 0.5: changes (0.1, 0) against (0, 0)
    target = torch.tensor([[[0.0], [0.1], [0.1]]])
    pred = torch.full((1, 3, 1), 0.5)
    mask = torch.ones(1, 3, 1, dtype=torch.bool)
    # Huber with delta 0.1 at an error of 0.1 is 0.5 * 0.01 = 0.005; mean over the two pairs 0.0025
    assert math.isclose(float(velocity(pred, target, mask)), 0.0025, rel_tol=1e-5)
    assert float(velocity(pred + target, target, mask)) < 1e-12  # an offset costs nothing: only changes count
    mask[0, 1, 0] = False  # frame 1 unrecorded: neither pair counts
    assert float(velocity(pred, target, mask)) == 0.0


def test_total_loss_adds_the_velocity_term_by_its_weight():
    target = torch.tensor([[[0.0], [0.1], [0.1]]])
    pred = torch.full((1, 3, 1), 0.05)
    mask = torch.ones(1, 3, 1, dtype=torch.bool)
    valid = torch.ones(1, 3, dtype=torch.bool)
    plain, _, _ = total_loss(pred, target, mask, valid, w2=0.0)
    weighted, _, _ = total_loss(pred, target, mask, valid, w2=0.0, w_vel=2.0)
    assert math.isclose(float(weighted - plain), 2.0 * 0.0025, rel_tol=1e-4)


def test_training_with_a_velocity_weight_optimises_the_velocity_term(tiny_shards, tmp_path):
    from dataset.shards.loader import load_takes
    from training.trainer import TrainConfig, train

    takes = load_takes(tiny_shards, subsets=["F1"])
    base = dict(model="bilstm_attn", hidden=8, epochs=2, lr=0.003, threads=1, max_runs_per_epoch=8, window=16)
    plain = train(TrainConfig(**base), takes, [], tmp_path / "plain", log=lambda _m: None, keep_last=True)
    moving = train(TrainConfig(**base, w_vel=4.0), takes, [], tmp_path / "vel", log=lambda _m: None, keep_last=True)
    # best_val is the mean training loss without validation takes: the velocity term adds to it
    assert moving["weights_sha"] != plain["weights_sha"] and moving["best_val"] > plain["best_val"]


def test_spread_is_the_gap_between_each_channels_std_and_the_truths():
    # channel 0: truth 0, 1, 0, 1 (std 0.5), prediction constant (std 0): gap 0.5; channel 1 equal: gap 0
    target = torch.tensor([[[0.0, 0.2], [1.0, 0.4], [0.0, 0.2], [1.0, 0.4]]])
    pred = torch.stack([torch.full((1, 4), 0.5), target[..., 1] + 0.3], dim=-1)
    mask = torch.ones(1, 4, 2, dtype=torch.bool)
    assert math.isclose(float(spread(pred, target, mask)), 0.25, rel_tol=1e-3)  # mean of 0.5 and 0
    mask[..., 1] = False  # an unrecorded channel is left out, not counted as a zero gap
    assert math.isclose(float(spread(pred, target, mask)), 0.5, rel_tol=1e-3)


def test_a_checkpoint_written_before_the_new_loss_weights_resumes(tiny_shards, tmp_path):
    from dataset.shards.loader import load_takes
    from training import checkpoint as ckpt
    from training.trainer import TrainConfig, train

    takes = load_takes(tiny_shards, subsets=["F1"])
    cfg = TrainConfig(model="bilstm_attn", hidden=8, epochs=3, lr=0.003, threads=1, max_runs_per_epoch=6, window=16)
    straight = train(cfg, takes, [], tmp_path / "straight", log=lambda _m: None, keep_last=True)
    out = tmp_path / "old"
    train(cfg, takes, [], out, log=lambda _m: None, keep_last=True, stop_after_epochs=1)
    saved = ckpt.load(out / "last.pt")
    for field in ("w_vel", "w_spread"):  # as an older a2f wrote it
        del saved["config"][field]
    ckpt.save(out / "last.pt", saved)
    logs: list[str] = []
    resumed = train(cfg, takes, [], out, log=logs.append, keep_last=True)
    assert any("resumed from" in line for line in logs) and resumed["weights_sha"] == straight["weights_sha"]
