"""Content hashes of files and folders, cached by (path, size, mtime_ns, inode)."""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import xxhash

from .errors import UserError
from . import faults
from .fsutil import atomic_write_bytes

CACHE_VERSION = 1
_CHUNK = 1 << 20
_RACY_NS = 2_000_000_000  # files touched this recently are re-hashed next time (racy-clean guard)


@dataclass(frozen=True)
class PathHash:
    """The recorded state of one dep or out."""

    path: str
    hash: str | None  # None: missing
    size: int = 0
    nfiles: int = 0

    def as_dict(self) -> dict[str, object]:
        """Lock-file form."""
        d: dict[str, object] = {"path": self.path, "hash": self.hash, "size": self.size}
        if self.path.endswith("/") or self.nfiles > 1:
            d["nfiles"] = self.nfiles
        return d


def hash_file_content(path: Path) -> str:
    """xxh3-128 of a file's bytes."""
    h = xxhash.xxh3_128()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


@contextlib.contextmanager
def _no_gc():
    """Cyclic garbage collection paused: walking 100k files makes 100k tuples, none of them cyclic, and the
    collector's passes over them cost more than the walk's own work (measured: 15% of a no-op run)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


class HashCache:
    """Per-workspace cache of file hashes, persisted as JSON under .a2f/."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.path = root / ".a2f" / "hashcache.json"
        self._lock = threading.Lock()
        self._entries: dict[str, list] = {}
        self._dirty = False
        self.hashed_bytes = 0
        try:
            with _no_gc():
                doc = json.loads(self.path.read_bytes())
            if doc.get("version") == CACHE_VERSION:
                self._entries = doc["files"]
        except (OSError, ValueError, KeyError, AttributeError):
            self._entries = {}

    def file_hash(self, rel: str, st: os.stat_result) -> str:
        """Hash of the file at workspace-relative `rel`, from cache when its stat is unchanged."""
        sig = [st.st_size, st.st_mtime_ns, st.st_ino]
        with self._lock:
            entry = self._entries.get(rel)
        if entry is not None and entry[:3] == sig:
            return entry[3]
        digest = hash_file_content(self.root / rel)
        now = time.time_ns()
        with self._lock:
            self.hashed_bytes += st.st_size
            if now - st.st_mtime_ns > _RACY_NS:
                self._entries[rel] = sig + [digest]
                self._dirty = True
            elif rel in self._entries:
                del self._entries[rel]
                self._dirty = True
        return digest

    def hash_path(self, rel: str) -> PathHash:
        """Hash of a dep or out: a file's content hash, or a folder's hash over its sorted listing."""
        faults.point("hash")
        full = self.root / rel.rstrip("/")
        try:
            st = full.stat()
        except (FileNotFoundError, NotADirectoryError):
            return PathHash(rel, None)
        if not os.path.isdir(full):
            return PathHash(rel, self.file_hash(rel.rstrip("/"), st), st.st_size, 1)
        base = rel.rstrip("/")
        with _no_gc():
            files = walk(full, base, self.root)
            pairs, size, missing = self._cached_digests(files)
        for i in missing:  # changed or new files: hashed now (and cached)
            pairs[i] = (files[i][0], self.file_hash(*files[i]))
        return PathHash(rel, folder_hash(base, pairs), size, len(files))

    def _cached_digests(self, files: list[tuple[str, os.stat_result]]) -> tuple[list, int, list[int]]:
        """(path, cached digest) per file whose stat is unchanged ((path, None) where it must be hashed), the total
        size, and the indices to hash: one pass under one lock, most of a no-op run's cost at 100k files."""
        out: list[tuple[str, str | None]] = []
        missing: list[int] = []
        size = 0
        get = self._entries.get
        with self._lock:
            for sub, st in files:
                entry = get(sub)
                n = st.st_size
                size += n
                if entry is not None and entry[0] == n and entry[1] == st.st_mtime_ns and entry[2] == st.st_ino:
                    out.append((sub, entry[3]))
                else:
                    missing.append(len(out))
                    out.append((sub, None))
        return out, size, missing

    def save(self) -> None:
        """Persist the cache if anything changed (atomically)."""
        with self._lock:
            if not self._dirty:
                return
            blob = json.dumps({"version": CACHE_VERSION, "files": self._entries}, separators=(",", ":")).encode()
            self._dirty = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(self.path, blob, fsync=False)

    def forget(self, prefix: str) -> None:
        """Drop cached entries under a removed path."""
        prefix = prefix.rstrip("/")
        with self._lock:
            for key in [k for k in self._entries if k == prefix or k.startswith(prefix + "/")]:
                del self._entries[key]
                self._dirty = True


def folder_hash(base: str, digests: list[tuple[str, str]]) -> str:
    """A folder's hash from its files' (workspace-relative path, content hash), in walk order."""
    cut = len(base) + 1
    text = "".join([f"{sub[cut:]}\0{digest}\n" for sub, digest in digests])
    return xxhash.xxh3_128(text.encode()).hexdigest()  # the same bytes as updating file by file


@functools.lru_cache(maxsize=16)
def _real_root(root: str) -> str:
    return os.path.realpath(root)


def _first(pair: tuple) -> str:
    return pair[0]


def walk(full: Path | str, rel: str, root: Path) -> list[tuple[str, os.stat_result]]:
    """(relative path, stat) of every file under a folder, sorted, skipping runner temp entries.

    Links to folders are followed only inside the workspace, and a link back into a folder already on
    the way down is a loop: both are a one-line UserError naming the link. Only links are resolved: a
    plain folder's real path is its parent's plus its name.
    """
    real_root = _real_root(str(root))
    stack: list[tuple[str, str, tuple[str, ...] | None]] = [(str(full), rel, None)]  # real paths found when needed
    found: list[tuple[str, os.stat_result]] = []
    add = found.append
    skip = (".a2f-tmp", ".a2f-old", ".a2f-bak")
    while stack:
        path, relp, above = stack.pop()
        prefix = relp + "/"
        with os.scandir(path) as it:
            for entry in it:
                name = entry.name
                if name.endswith(skip):
                    continue
                if not entry.is_dir():
                    try:
                        add((prefix + name, entry.stat()))
                    except FileNotFoundError:
                        pass
                    continue
                sub = prefix + name
                if above is None:  # the top folder's real path, needed only once it has a folder inside
                    above = (os.path.realpath(path),)
                real = os.path.realpath(entry.path) if entry.is_symlink() else os.path.join(above[-1], name)
                if entry.is_symlink():
                    if real != real_root and not real.startswith(real_root + os.sep):
                        raise UserError(f"{sub}: a symlink to {real}, outside the workspace: not followed (copy or mount the data inside)", code=2)
                    if any(a == real or a.startswith(real + os.sep) for a in above):  # leads to itself or above
                        raise UserError(f"{sub}: a symlink loop (it leads back to {os.path.relpath(real, real_root)})", code=2)
                stack.append((entry.path, sub, (*above, real)))
    found.sort(key=_first)
    return found
