"""The Faceshift-style solver export (`solver.csv`): its columns, and the one writer of it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dag.escape import csv_line

from .channels import HEAD_POSE

TIME, FRAME, TRACKING = "timestamp", "frame", "tracking"


def header(channel_names: list[str]) -> list[str]:
    """Column names in export order: time, frame, tracking, head pose, then blendshapes."""
    return [TIME, FRAME, TRACKING, *HEAD_POSE, *channel_names]


def write(path: Path, timestamps: np.ndarray, frames: np.ndarray, tracking: np.ndarray, head: np.ndarray,
          values: np.ndarray, channel_names: list[str]) -> None:
    """Write one row per solved frame; blendshapes on the 0-100 scale."""
    cols = header(channel_names)
    n = len(timestamps)
    assert values.shape == (n, len(channel_names)) and head.shape == (n, 6)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(csv_line(cols))  # names with ',', quotes or newlines quoted: the header has as many fields as a row
        block = np.concatenate([head, values], axis=1)
        for i in range(0, n, 4096):
            lines = []
            for t, f, k, row in zip(timestamps[i:i + 4096], frames[i:i + 4096], tracking[i:i + 4096], block[i:i + 4096]):
                lines.append(f"{t:.6f},{int(f)},{int(k)}," + ",".join(f"{v:.3f}" for v in row))
            fh.write("\n".join(lines) + "\n")
