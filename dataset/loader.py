"""PyTorch views of the shards: per-frame 64 x 39 windows cut at load time, never across takes.

Every take's features are padded by repeating its edge frames and laid end to end in one array; the
window of a frame is a slice of it (`window_starts`), so a batch is one fancy-index gather and a single
item is a zero-copy view (torch.unfold).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.dataset as ds
import torch
from torch.utils.data import Dataset, IterableDataset, get_worker_info

from .features import pad_for_windows
from .schema import N_CHANNELS
from .shard import MANIFEST


@dataclass
class TakeArrays:
    """One take's rows from the shards."""

    take: str
    subset: str
    features: np.ndarray  # (n, dim) float32
    targets: np.ndarray  # (n, 51) float32, 0-100
    mask: np.ndarray  # (n, 51) bool
    valid: np.ndarray  # (n,) bool


def load_takes(root: Path, subsets: list[str] | None = None, split: str | None = None) -> list[TakeArrays]:
    """Read the takes of some subsets and one split from a shard dataset, in take and frame order."""
    manifest = json.loads((root / MANIFEST).read_text())
    dim = int(manifest["feature_dim"])
    data = ds.dataset(root, format="parquet", partitioning="hive")
    expr = None
    if subsets:
        expr = pc.field("subset").isin(subsets)
    if split:
        e = pc.field("split") == split
        expr = e if expr is None else expr & e
    table = data.to_table(filter=expr, columns=["take", "frame", "mfcc", "blendshapes", "mask", "valid", "subset"])
    if table.num_rows == 0:
        return []
    table = table.sort_by([("take", "ascending"), ("frame", "ascending")])
    takes = table.column("take").to_numpy(zero_copy_only=False)
    # owned, writable copies: Arrow's buffers are read-only, and torch may not wrap those
    feats = np.array(table.column("mfcc").combine_chunks().flatten(), dtype=np.float32).reshape(-1, dim)
    targets = np.array(table.column("blendshapes").combine_chunks().flatten(), dtype=np.float32).reshape(-1, N_CHANNELS)
    mask = np.array(table.column("mask").combine_chunks().flatten(), dtype=bool).reshape(-1, N_CHANNELS)
    valid = np.array(table.column("valid").to_numpy(zero_copy_only=False), dtype=bool)
    subset = table.column("subset").to_numpy(zero_copy_only=False)
    bounds = np.flatnonzero(np.r_[True, takes[1:] != takes[:-1], True])
    out = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        out.append(TakeArrays(str(takes[lo]), str(subset[lo]), feats[lo:hi], targets[lo:hi], mask[lo:hi], valid[lo:hi]))
    return out


class FrameWindows(Dataset):
    """(window (64, dim), targets (51,) in 0-1, mask (51,)) per valid frame; `__getitems__` serves whole batches."""

    def __init__(self, takes: list[TakeArrays], window: int = 64, only_valid: bool = True) -> None:
        self.window = window
        dim = takes[0].features.shape[1] if takes else 0
        padded, starts, rows = [], [], []
        offset = row0 = 0
        for t in takes:
            padded.append(pad_for_windows(t.features, window))
            idx = np.flatnonzero(t.valid) if only_valid else np.arange(len(t.valid))
            starts.append(offset + idx)  # window of frame k starts at k in the take's padded block
            rows.append(row0 + idx)
            offset += len(padded[-1])
            row0 += len(t.valid)
        self.features = torch.from_numpy(np.concatenate(padded) if takes else np.zeros((0, dim), np.float32))
        self.starts = np.concatenate(starts) if takes else np.zeros(0, np.int64)
        self.rows = np.concatenate(rows) if takes else np.zeros(0, np.int64)
        self.targets = torch.from_numpy((np.concatenate([t.targets for t in takes]) if takes
                                         else np.zeros((0, N_CHANNELS), np.float32)) / 100.0).float()
        self.mask = torch.from_numpy(np.concatenate([t.mask for t in takes]) if takes else np.zeros((0, N_CHANNELS), bool))
        self._offsets = torch.arange(window)

    def __len__(self) -> int:
        return len(self.starts)

    def window_view(self, i: int) -> torch.Tensor:
        """Zero-copy (window, dim) view of item i."""
        s = int(self.starts[i])
        return self.features.narrow(0, s, self.window)

    def __getitem__(self, i: int):
        r = int(self.rows[i])
        return self.window_view(i), self.targets[r], self.mask[r]

    def __getitems__(self, indices: list[int]):
        idx = torch.as_tensor(np.asarray(indices))
        starts = torch.from_numpy(self.starts[idx.numpy()])
        gather = self.features[starts[:, None] + self._offsets[None, :]]
        rows = torch.from_numpy(self.rows[idx.numpy()])
        return gather, self.targets[rows], self.mask[rows]


def collate_batch(batch):
    """DataLoader collate for `__getitems__` batches (already stacked)."""
    return batch


class ContiguousRuns(IterableDataset):
    """Runs of `run_length` consecutive frames of one take, for losses between adjacent frames.

    Each item is (windows (R, 64, dim), targets (R, 51), mask (R, 51), valid (R,)). Takes are shared out
    between DataLoader workers; the order is shuffled per epoch from `seed` and `epoch`.
    """

    def __init__(self, takes: list[TakeArrays], run_length: int = 32, window: int = 64, shuffle: bool = True,
                 seed: int = 0) -> None:
        self.takes = takes
        self.run_length = run_length
        self.window = window
        self.shuffle = shuffle
        self.seed = seed
        self.epoch = 0
        self.rank, self.world = 0, 1
        self.padded = [torch.from_numpy(pad_for_windows(t.features, window)) for t in takes]

    def set_epoch(self, epoch: int) -> None:
        """Change the shuffle order."""
        self.epoch = epoch

    def shard(self, rank: int, world: int) -> None:
        """Serve only every `world`-th run from `rank` (distributed training; same count on every rank)."""
        self.rank, self.world = rank, world

    def runs(self) -> list[tuple[int, int]]:
        """(take index, first frame) of every run, in this epoch's order."""
        out = [(ti, k) for ti, t in enumerate(self.takes) for k in range(0, len(t.valid) - self.run_length + 1, self.run_length)]
        if self.shuffle:
            rng = np.random.default_rng([self.seed, self.epoch])
            rng.shuffle(out)
        return out

    def __iter__(self):
        runs = self.runs()
        if self.world > 1:
            per = len(runs) // self.world
            runs = runs[self.rank::self.world][:per]
        info = get_worker_info()
        if info is not None:
            runs = runs[info.id::info.num_workers]
        for ti, k in runs:
            t = self.takes[ti]
            view = self.padded[ti].unfold(0, self.window, 1).transpose(1, 2)  # (n, window, dim), no copy
            sl = slice(k, k + self.run_length)
            yield (view[sl], torch.from_numpy(t.targets[sl] / 100.0).float(), torch.from_numpy(t.mask[sl]),
                   torch.from_numpy(t.valid[sl]))
