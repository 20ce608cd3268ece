"""PyTorch views of the shards: per-frame 64 x 39 windows cut at load time, never across takes.

Every take's features are padded by repeating its edge frames and laid end to end in one array; the
window of a frame is a slice of it (`window_starts`), so a batch is one fancy-index gather and a single
item is a zero-copy view (torch.unfold).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset, IterableDataset, get_worker_info

from capture.records import read_json
from dag import credentials
from dag.errors import InputError, show

from dataset.features.mfcc import pad_for_windows, window_reach
from dataset.shards.remote import LAYOUT, LAYOUT_FIELD, object_key
from dataset.features.lpc import LPC_DIM
from dataset.schema import SHARD_VERSION, SHARD_VERSIONS_READ, matrix
from dataset.features.stage import sha256_file
from dataset.shards.stage import MANIFEST


class RigMismatch(InputError):
    """Takes of different rigs asked for in one dataset or batch."""


@dataclass
class TakeArrays:
    """One take's rows from the shards."""

    take: str
    subset: str
    features: np.ndarray  # (n, dim) float32
    targets: np.ndarray  # (n, channels) float32, 0-100, in the rig's order
    mask: np.ndarray  # (n, channels) bool
    valid: np.ndarray  # (n,) bool
    rig: str = "faceshift51"
    padded: np.ndarray | None = None  # features padded for 64-frame windows, when loaded from a cache (features: a view)
    lpc: np.ndarray | None = None  # (n, 128) float32 FACEGOOD-style LPC (dataset/features/lpc.py); None: the shard has no lpc column

    def padded_for(self, window: int, future: int | None = None) -> np.ndarray:
        """The features padded for windows of `window` frames with `future` after their frame (None: centred): the
        cached array when its padding holds them (a view of it), else a copy."""
        past, ahead = window_reach(window, future)
        cached_past, cached_ahead = window_reach(CACHE_WINDOW)
        if self.padded is not None and past <= cached_past and ahead <= cached_ahead:
            lo = cached_past - past  # edge rows repeated: any fewer of them are a slice of the cached padding
            return self.padded[lo: lo + len(self.valid) + window - 1]
        return pad_for_windows(self.features, window, future)


def is_remote(root) -> bool:
    """Whether a shard location is an s3:// URI rather than a folder."""
    return str(root).startswith("s3://")


MANIFEST_LIMIT = 64 << 20  # bytes: a manifest beyond this is not read


class _Store:
    """A shard dataset's files, in a local folder or behind an s3:// URI (endpoint and scheme may ride in the URI's
    query; credentials come from the environment and are refused in the URI), read through one pyarrow filesystem."""

    def __init__(self, root) -> None:
        from pyarrow import fs

        self.root = root
        self.remote = is_remote(root)
        if self.remote:
            if credentials.in_uri(str(root)):
                raise ValueError(credentials.refusal(str(root)))
            try:
                self.fs, self.base = fs.FileSystem.from_uri(str(root))
            except (OSError, ValueError) as exc:
                raise ValueError(f"{root}: not a usable S3 location ({' '.join(str(exc).split())[:160]})") from None
        else:
            self.fs, self.base = fs.LocalFileSystem(), str(Path(root))
        self.base = self.base.rstrip("/")
        self.fix = "push again" if self.remote else "rerun shard"

    def where(self, rel: str) -> str:
        """How messages name a file of the dataset."""
        return f"{str(self.root).split('?')[0].rstrip('/')}/{rel}"

    def read_bytes(self, rel: str, limit: int) -> bytes:
        """At most `limit` + 1 bytes of a file; FileNotFoundError when absent, ValueError for an unreachable store."""
        from pyarrow import fs

        try:
            info = self.fs.get_file_info(f"{self.base}/{rel}")
            if info.type != fs.FileType.File:
                raise FileNotFoundError(rel)
            with self.fs.open_input_stream(f"{self.base}/{rel}") as fh:  # no buffer beyond what the file holds
                return fh.read(min(limit, info.size if info.size is not None else limit) + 1)
        except FileNotFoundError:
            raise
        except OSError as exc:
            raise ValueError(f"{self.where(rel)}: cannot be read ({' '.join(str(exc).split())[:160]})") from None

    def parquet_files(self) -> dict[str, int]:
        """Relative path -> size of every .parquet file under the dataset."""
        from pyarrow import fs

        try:
            infos = self.fs.get_file_info(fs.FileSelector(self.base, recursive=True, allow_not_found=True))
        except OSError as exc:
            raise ValueError(f"{self.root}: cannot be listed ({' '.join(str(exc).split())[:160]})") from None
        return {i.path[len(self.base) + 1:]: i.size for i in infos
                if i.type == fs.FileType.File and i.path.endswith(".parquet")}


def read_manifest(root) -> dict:
    """A shard dataset's manifest (a folder or an s3:// URI); ValueError naming the file when it is missing, of
    another version, or lists a part badly."""
    import json

    store = _Store(root)
    path = store.where(MANIFEST)
    if not is_remote(root):
        manifest = read_json(Path(root) / MANIFEST, missing="missing (not a shard dataset; run `a2f run shard`)")
    else:
        try:
            data = store.read_bytes(MANIFEST, MANIFEST_LIMIT)
            if len(data) > MANIFEST_LIMIT:
                raise ValueError(f"{path}: over {MANIFEST_LIMIT >> 20} MB, not read")
            manifest = json.loads(data)
        except FileNotFoundError:
            raise ValueError(f"{path}: missing (not a shard dataset; push one with `a2f push`)") from None
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("schema_version") not in SHARD_VERSIONS_READ:
        raise ValueError(f"{path}: shard schema {manifest.get('schema_version') if isinstance(manifest, dict) else None!r}, expected {SHARD_VERSION}; rerun shard")
    if manifest.get(LAYOUT_FIELD, LAYOUT) != LAYOUT:
        raise ValueError(f"{path}: {LAYOUT_FIELD} {show(manifest.get(LAYOUT_FIELD))}, this a2f reads {LAYOUT}; update a2f")
    _check_listed(manifest.get("files"), path)
    return manifest


def _check_listed(files: object, where: str) -> None:
    """ValueError naming the manifest's first part entry that is not {rel: {sha256, bytes}} with rel inside the dataset."""
    if not isinstance(files, dict):
        raise ValueError(f"{where}: files: not a mapping of part files")
    for rel, info in files.items():
        if not isinstance(rel, str) or rel.startswith("/") or any(p in ("", ".", "..") for p in rel.split("/")):
            raise ValueError(f"{where}: files: {show(rel)} is not a path inside the dataset")
        if not isinstance(info, dict) or not isinstance(info.get("bytes"), int) or info["bytes"] < 0:
            raise ValueError(f"{where}: files.{show(rel)}: bytes missing or not a count")
        try:
            object_key(info.get("sha256"))
        except ValueError as exc:
            raise ValueError(f"{where}: files.{show(rel)}: {exc}") from None


def shards_key(manifest: dict) -> str:
    """A content key of a shard dataset: its files' sha256, its splits and feature params."""
    import hashlib
    import json

    blob = json.dumps({"files": {k: v["sha256"] for k, v in (manifest.get("files") or {}).items()},
                       "splits": manifest.get("splits"), "features": manifest.get("features")}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def part_keys(store: _Store, manifest: dict, subsets: list[str] | None, split: str | None) -> dict[str, str]:
    """Each chosen part file's key in the store (its path, or `objects/<sha256>.parquet` on a remote pushed by content),
    after checking the listing: ValueError naming the first part that is missing, unlisted or of another size."""
    listed = manifest.get("files") or {}
    by_content = store.remote and LAYOUT_FIELD in manifest
    keys = {rel: object_key(info["sha256"]) if by_content else rel for rel, info in listed.items()}
    there = store.parquet_files()
    chosen = {r for r in listed if _chosen(r, subsets, split)}
    if not by_content:  # a folder (or an older remote) holds exactly its listed parts
        chosen |= {r for r in there if _chosen(r, subsets, split)}
    for rel in sorted(chosen):
        if rel not in listed:
            raise ValueError(f"{store.where(rel)}: not listed in {store.where(MANIFEST)} ({store.fix})")
        if keys[rel] not in there:
            raise ValueError(f"{store.where(keys[rel])}: listed in {store.where(MANIFEST)} but missing ({store.fix})")
        if there[keys[rel]] != listed[rel]["bytes"]:
            raise ValueError(_differs(store, keys[rel]))
    return {rel: keys[rel] for rel in sorted(chosen)}


def _differs(store: _Store, key: str) -> str:
    since = "" if store.remote else " since it was written"
    return f"{store.where(key)}: sha256 differs from {store.where(MANIFEST)}: truncated or edited{since} ({store.fix})"


def checked_bytes(store: _Store, key: str, info: dict) -> bytes:
    """A part file's bytes, read once and equal in size and sha256 to its manifest entry (the bytes then parsed)."""
    import hashlib

    try:
        data = store.read_bytes(key, info["bytes"])
    except FileNotFoundError:
        raise ValueError(f"{store.where(key)}: listed in {store.where(MANIFEST)} but missing ({store.fix})") from None
    if len(data) != info["bytes"] or hashlib.sha256(data).hexdigest() != info["sha256"]:
        raise ValueError(_differs(store, key))
    return data


def _partition(rel: str) -> dict[str, str]:
    """The Hive partition keys of a part file's path (`subset=F1/split=train/...`)."""
    return dict(p.split("=", 1) for p in rel.split("/")[:-1] if "=" in p)


def _chosen(rel: str, subsets: list[str] | None, split: str | None) -> bool:
    keys = _partition(rel)
    return (not subsets or keys.get("subset") in subsets) and (not split or keys.get("split") == split)


def one_rig(manifest: dict, subsets: list[str], where: str) -> str:
    """The rig shared by `subsets`; RigMismatch names two subsets of different rigs."""
    rigs = {s: manifest["subsets"][s]["rig"] for s in subsets if s in manifest.get("subsets", {})}
    names = sorted(set(rigs.values()))
    if len(names) > 1:
        a = next(s for s in subsets if rigs.get(s) == names[0])
        b = next(s for s in subsets if rigs.get(s) == names[1])
        raise RigMismatch(f"{where}: subsets {a} (rig {names[0]}) and {b} (rig {names[1]}) cannot be mixed; load one rig at a time")
    return names[0] if names else ""


TAKE_COLUMNS = ["take", "frame", "mfcc", "blendshapes", "mask", "valid"]
CACHE_VERSION = "2"  # 2: a take's lpc array beside its others, takes.json a record ({"takes", "lpc"})
CACHE_WINDOW = 64  # the cached features are padded for windows of this many frames (the paper's)


def load_takes(root, subsets: list[str] | None = None, split: str | None = None,
               cache: Path | None = None) -> list[TakeArrays]:
    """Read the takes of some subsets and one split from a shard dataset, in take and frame order (one rig only).

    Each part file is read once, checked against the manifest's sha256, and parsed from those same bytes, one at a
    time. With `cache` (a local folder), each file's takes are kept there uncompressed under the file's sha256 and
    memory-mapped: the takes then cost page cache, shared between processes and given back under pressure, instead
    of the process's own memory. The cache is filled only from checked bytes, so a later load takes a file's takes
    from it after checking the file's size (and, in a local folder, its sha256) without parsing it, or, from a
    remote, without downloading it; an entry found damaged is rebuilt.
    """
    manifest = read_manifest(root)
    dim = int(manifest["feature_dim"])
    rig = one_rig(manifest, subsets or sorted(manifest.get("subsets", {})), str(root))
    width = len(manifest["rigs"][rig]["channels"]) if rig else 0
    store = _Store(root)
    listed = manifest.get("files") or {}
    out = []
    for rel, key in part_keys(store, manifest, subsets, split).items():
        subset = _partition(rel).get("subset", "")
        read = lambda key=key, info=listed[rel]: _read_file(checked_bytes(store, key, info), dim, width)  # noqa: E731
        if cache is None:
            takes = read()
        else:
            if not store.remote and sha256_file(Path(store.base) / key) != listed[rel]["sha256"]:
                raise ValueError(_differs(store, key))  # a cached copy never hides an edited local file
            takes = _cached(Path(cache), listed[rel]["sha256"], read)
        out += [TakeArrays(take, subset, a["features"], a["targets"], a["mask"], a["valid"], rig, a.get("padded"),
                           a.get("lpc")) for take, a in takes if len(a["valid"])]
    return sorted(out, key=lambda t: t.take)


def _read_file(data: bytes, dim: int, width: int) -> list[tuple[str, dict[str, np.ndarray]]]:
    """A part file's takes from its checked bytes (one per file as the shard stage writes them; more in older or
    hand-made datasets), each in frame order, as owned, writable arrays (torch may not wrap Arrow's read-only buffers)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    has_lpc = "lpc" in pq.read_schema(pa.BufferReader(data)).names
    table = pq.read_table(pa.BufferReader(data), columns=TAKE_COLUMNS + ["lpc"] * has_lpc)
    table = table.sort_by([("take", "ascending"), ("frame", "ascending")])
    takes = table.column("take").to_numpy(zero_copy_only=False)
    feats = np.array(table.column("mfcc").combine_chunks().flatten(), dtype=np.float32).reshape(-1, dim)
    targets = matrix(table.column("blendshapes"), width, np.float32)
    mask = matrix(table.column("mask"), width, bool)
    valid = np.array(table.column("valid").to_numpy(zero_copy_only=False), dtype=bool)
    lpc = matrix(table.column("lpc"), LPC_DIM, np.float32) if has_lpc else None
    bounds = np.flatnonzero(np.r_[True, takes[1:] != takes[:-1], True]) if len(takes) else np.array([0])
    return [(str(takes[lo]), {"features": feats[lo:hi], "targets": targets[lo:hi], "mask": mask[lo:hi],
                              "valid": valid[lo:hi], **({"lpc": lpc[lo:hi]} if has_lpc else {})})
            for lo, hi in zip(bounds[:-1], bounds[1:])]


def _cached(cache: Path, sha: str, read) -> list[tuple[str, dict[str, np.ndarray]]]:
    """A part file's takes memory-mapped from `cache/v2/<sha256>/`, written first when absent (each take's features
    padded for 64-frame windows, its own features a view into them); an entry that fails its check is set aside and
    written again."""
    folder = cache / f"v{CACHE_VERSION}" / sha
    for attempt in range(3):
        if not (folder / "takes.json").is_file():  # written last: its presence means the folder is whole
            _fill(folder, read())
        try:
            return _open_entry(folder)
        except (OSError, ValueError) as exc:
            problem = " ".join(str(exc).split())[:160]
            _set_aside(folder)  # damaged (a file deleted or truncated), or being set aside by another process
    raise ValueError(f"{folder}: take cache entry still unreadable after rebuilding it ({problem}); delete {cache}")


def _fill(folder: Path, takes: list[tuple[str, dict[str, np.ndarray]]]) -> None:
    import json

    from dag import durable

    has_lpc = bool(takes) and all("lpc" in a for _, a in takes)
    with durable.placing_once(folder) as tmp:  # two trainings may fill the same take at once
        for i, (_, a) in enumerate(takes):
            np.save(tmp / f"{i}.padded.npy", pad_for_windows(a["features"], CACHE_WINDOW), allow_pickle=False)
            for n in ("targets", "mask", "valid") + ("lpc",) * has_lpc:
                np.save(tmp / f"{i}.{n}.npy", a[n], allow_pickle=False)
        (tmp / "takes.json").write_text(json.dumps({"takes": [t for t, _ in takes], "lpc": has_lpc}))


def _set_aside(folder: Path) -> None:
    """Move a cache entry out of the way (one rename, so no reader sees half of it) and remove it."""
    import os
    import shutil

    from dag import durable

    aside = folder.with_name(f".{folder.name}.{os.getpid()}{durable.TMP_MARK}-bad")
    try:
        os.rename(folder, aside)
    except OSError:
        return  # already gone
    shutil.rmtree(aside, ignore_errors=True)


def _open_entry(folder: Path) -> list[tuple[str, dict[str, np.ndarray]]]:
    """A cache entry's takes, each file's header and length checked against the take's frame count."""
    import json

    record = json.loads((folder / "takes.json").read_text())
    names = record.get("takes") if isinstance(record, dict) else None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names) or not isinstance(record.get("lpc"), bool):
        raise ValueError("takes.json: not a record of take names and whether they have LPC")
    out = []
    for i, take in enumerate(names):
        a = _mapped(folder, i, record["lpc"])
        n = len(a["valid"])
        kinds = {k: (v.dtype, v.shape[0]) for k, v in a.items() if k != "features"}
        want = {"padded": (np.float32, n + CACHE_WINDOW - 1), "targets": (np.float32, n), "mask": (np.bool_, n),
                "valid": (np.bool_, n), **({"lpc": (np.float32, n)} if record["lpc"] else {})}
        if kinds != want or a["padded"].ndim != 2 or a["targets"].shape != a["mask"].shape or \
                ("lpc" in a and a["lpc"].shape != (n, LPC_DIM)):
            raise ValueError(f"take {i}: arrays of unequal lengths or kinds")
        out.append((take, a))
    return out


def _mapped(folder: Path, i: int, lpc: bool = False) -> dict[str, np.ndarray]:
    """One cached take's arrays, memory-mapped copy-on-write (writable, yet the file is never changed)."""
    names = ("padded", "targets", "mask", "valid") + ("lpc",) * lpc
    out = {n: np.load(folder / f"{i}.{n}.npy", mmap_mode="c", allow_pickle=False) for n in names}
    half = CACHE_WINDOW // 2
    out["features"] = out["padded"][half: len(out["padded"]) - (CACHE_WINDOW - half - 1)]
    return out


class FrameWindows(Dataset):
    """(window (64, dim), targets (channels,) in 0-1, mask (channels,)) per valid frame, the window holding `future`
    frames after the frame (None: centred); `__getitems__` serves batches."""

    def __init__(self, takes: list[TakeArrays], window: int = 64, only_valid: bool = True,
                 future: int | None = None) -> None:
        self.window = window
        check_one_rig(takes)
        dim = takes[0].features.shape[1] if takes else 0
        width = takes[0].targets.shape[1] if takes else 0
        padded, starts, rows = [], [], []
        offset = row0 = 0
        for t in takes:
            padded.append(t.padded_for(window, future))
            idx = np.flatnonzero(t.valid) if only_valid else np.arange(len(t.valid))
            starts.append(offset + idx)  # window of frame k starts at k in the take's padded block
            rows.append(row0 + idx)
            offset += len(padded[-1])
            row0 += len(t.valid)
        self.features = torch.from_numpy(np.concatenate(padded) if takes else np.zeros((0, dim), np.float32))
        self.starts = np.concatenate(starts) if takes else np.zeros(0, np.int64)
        self.rows = np.concatenate(rows) if takes else np.zeros(0, np.int64)
        self.targets = torch.from_numpy((np.concatenate([t.targets for t in takes]) if takes
                                         else np.zeros((0, width), np.float32)) / 100.0).float()
        self.mask = torch.from_numpy(np.concatenate([t.mask for t in takes]) if takes else np.zeros((0, width), bool))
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


def check_one_rig(takes: list[TakeArrays]) -> None:
    """RigMismatch unless every take has the same rig and width."""
    kinds = sorted({(t.rig, t.targets.shape[1]) for t in takes})
    if len(kinds) > 1:
        a = next(t for t in takes if (t.rig, t.targets.shape[1]) == kinds[0])
        b = next(t for t in takes if (t.rig, t.targets.shape[1]) == kinds[1])
        raise RigMismatch(f"takes {a.take} (rig {a.rig}, {kinds[0][1]} channels) and {b.take} (rig {b.rig}, "
                          f"{kinds[1][1]} channels) cannot share a batch")


def collate_batch(batch):
    """DataLoader collate for `__getitems__` batches (already stacked)."""
    return batch


def run_starts(frames: int, run_length: int) -> range:
    """First frames of the runs of `run_length` consecutive frames that a take of `frames` frames is cut into."""
    return range(0, frames - run_length + 1, run_length)


class ContiguousRuns(IterableDataset):
    """Runs of `run_length` consecutive frames of one take, for losses between adjacent frames.

    Each item is (windows (R, 64, dim), targets (R, channels), mask (R, channels), valid (R,)), each window holding
    `future` frames after its frame (None: centred). Takes are shared out between DataLoader workers; the order is
    shuffled per epoch from `seed` and `epoch`; with `per_epoch`, an epoch serves only the first that many runs of it.
    """

    def __init__(self, takes: list[TakeArrays], run_length: int = 32, window: int = 64, shuffle: bool = True,
                 seed: int = 0, future: int | None = None, per_epoch: int | None = None) -> None:
        check_one_rig(takes)
        self.takes = takes
        self.per_epoch = per_epoch  # None: every run each epoch; else the first this many of the epoch's order
        self.run_length = run_length
        self.window = window
        self.shuffle = shuffle
        self.seed = seed
        self.epoch = 0
        self.rank, self.world = 0, 1
        self.padded = [torch.from_numpy(t.padded_for(window, future)) for t in takes]

    def set_epoch(self, epoch: int) -> None:
        """Change the shuffle order."""
        self.epoch = epoch

    def shard(self, rank: int, world: int) -> None:
        """Serve only every `world`-th run from `rank` (distributed training; same count on every rank)."""
        self.rank, self.world = rank, world

    def runs(self) -> list[tuple[int, int]]:
        """(take index, first frame) of every run, in this epoch's order."""
        out = [(ti, k) for ti, t in enumerate(self.takes) for k in run_starts(len(t.valid), self.run_length)]
        if self.shuffle:
            rng = np.random.default_rng([self.seed, self.epoch])
            rng.shuffle(out)
        return out if self.per_epoch is None else out[: self.per_epoch]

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
