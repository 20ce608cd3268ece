"""TensorBoard event files of a training run (the `tensorboard` extra), under logs/tensorboard/: they carry wall-clock
times and the host name, so they live with the logs, not with the byte-identical outputs."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable


class Board:
    """Per-epoch scalars: train loss, validation RMSE, learning rate, windows per second; a no-op without tensorboard."""

    def __init__(self, folder: Path, log: Callable[[str], None] = print) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            self.writer = None
            log("tensorboard not installed (pip install 'a2f[tensorboard]'): no event files written")
            return
        folder.mkdir(parents=True, exist_ok=True)
        self.writer = SummaryWriter(log_dir=str(folder))

    def epoch(self, event: dict[str, Any]) -> None:
        """Record one finished epoch (an `epoch_end` progress event)."""
        if self.writer is None:
            return
        step = int(event["epoch"])
        for tag, key in (("loss/train", "train_loss"), ("rmse/validation", "val_rmse"), ("optim/lr", "lr"),
                         ("speed/windows_per_s", "windows_per_s")):
            if event.get(key) is not None:
                self.writer.add_scalar(tag, float(event[key]), step)
        self.writer.flush()

    def close(self) -> None:
        """Flush and close the event file."""
        if self.writer is not None:
            self.writer.close()
