"""Training writes TensorBoard event files beside its logs: loss, validation RMSE, learning rate, windows/s."""

from __future__ import annotations


def test_training_writes_tensorboard_events(daily):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    folder = daily / "logs" / "tensorboard" / "F" / "bilstm_attn_8"
    acc = EventAccumulator(str(folder))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"loss/train", "rmse/validation", "optim/lr", "speed/windows_per_s"} <= tags
    assert [e.step for e in acc.Scalars("loss/train")] == [1, 2]  # the tiny profile's two epochs
