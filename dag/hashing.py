"""Content hashes of files and folders, cached by (path, size, mtime_ns, inode)."""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import os
import threading
import time
from array import array
from dataclasses import dataclass
from pathlib import Path
from stat import S_ISDIR, S_ISLNK, S_ISREG

import xxhash

from .errors import UserError
from .names import external
from . import faults
from .fsutil import atomic_write_bytes, state_dir

CACHE_VERSION = 1
_CHUNK = 1 << 20
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | getattr(os, "O_CLOEXEC", 0)
_SKIP = (".a2f-tmp", ".a2f-old", ".a2f-bak")  # runner temp entries, never hashed
_U64 = (1 << 64) - 1  # stat numbers as unsigned 64-bit in the listing stamp (mtimes before 1970 or after 2262)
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
    """xxh3-128 of a regular file's bytes (opened without blocking, checked as what it is once open: a path swapped
    for a FIFO or a device after its stat is refused, never read)."""
    h = xxhash.xxh3_128()
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with open(fd, "rb") as fh:
        if not S_ISREG(os.fstat(fd).st_mode):
            raise UserError(f"{path}: not a regular file: a2f hashes only regular files and folders", code=2)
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
    """Per-workspace cache of file hashes, persisted as JSON under .a2f/, and a small one of the deps' and outs' own
    hashes (files by stat, folders by their listing's stats), so a no-op run never loads the per-file entries."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.path = state_dir(root) / "hashcache.json"
        self.paths_path = root / ".a2f" / "pathcache.json"
        self._lock = threading.Lock()
        self._load_lock = threading.Lock()
        self._file_entries: dict[str, list] | None = None  # read on first need
        self._dirty = False
        # "dir/": [listing stamp, hash, size, files]; "file": [size, mtime_ns, inode, hash]
        self._paths: dict[str, list] = _read_cache(self.paths_path)
        self._paths_dirty = False
        self.hashed_bytes = 0
        self._real_dirs: dict[str, str] = {}  # folder -> its real path, for the deps and outs inside it

    @property
    def _entries(self) -> dict[str, list]:
        """Per-file entries: path -> [size, mtime_ns, inode, digest]."""
        if self._file_entries is None:
            with self._load_lock:
                if self._file_entries is None:
                    self._file_entries = _read_cache(self.path)
        return self._file_entries

    def file_hash(self, rel: str, st: os.stat_result, stat_at_ns: int | None = None) -> str:
        """Hash of the file at workspace-relative `rel`, from cache when its stat is unchanged; `stat_at_ns`: a clock
        reading taken before `st` was (the racy guard compares the file's mtime with it)."""
        before = time.time_ns() if stat_at_ns is None else stat_at_ns
        sig = _sig(st)
        with self._lock:
            entry = self._entries.get(rel)
        if entry is not None and entry[:3] == sig:
            return entry[3]
        digest = hash_file_content(self.root / rel)
        with self._lock:
            self.hashed_bytes += st.st_size
            self._dirty |= _keep(self._entries, rel, sig + [digest], before - st.st_mtime_ns > _RACY_NS)
        return digest

    def hash_path(self, rel: str) -> PathHash:
        """Hash of a dep or out: a file's content hash, or a folder's hash over its sorted listing."""
        faults.point("hash")
        full = self.root / rel.rstrip("/")
        t0 = time.time_ns()  # before any stat: a file is trusted by its stat only if written 2 s before this
        try:
            st = full.stat()
        except (FileNotFoundError, NotADirectoryError):
            return PathHash(rel, None)
        base = rel.rstrip("/")
        with _no_gc():
            files, stamp, known = self.lookup(full, base, st)
            if known is not None:
                return PathHash(rel, *known)
            if stamp is None:  # a file
                digest = self.file_hash(base, st, t0)
                self._remember(base, _sig(st) + [digest], st.st_mtime_ns, t0)
                return PathHash(rel, digest, st.st_size, 1)
            pairs, size, missing = self._cached_digests(files)
        for i in missing:  # changed or new files: hashed now (and cached)
            pairs[i] = (files[i][0], self.file_hash(*files[i], t0))
        digest = folder_hash(base, pairs)
        newest = max((st.st_mtime_ns for _, st in files), default=0)
        self._remember(base + "/", [stamp, digest, size, len(files)], newest, t0)
        return PathHash(rel, digest, size, len(files))

    def lookup(self, full: Path | str, base: str, st: os.stat_result) -> tuple[list, str | None, tuple | None]:
        """A dep's or out's files (path, stat), its listing stamp (None for a file) and, when its stats are those its
        hash was taken with, the recorded (hash, size, files); the files are sorted whenever that is None."""
        self._admit(str(full), base, st)
        if not S_ISDIR(st.st_mode):
            return [(base, st)], None, self.known_file(base, st)
        files = walk(full, base, self.root, ordered=False)
        stamp = listing_stamp(files)
        known = self.known_folder(base, stamp)
        if known is None:
            files.sort(key=_first)
        return files, stamp, known

    def _admit(self, full: str, base: str, st: os.stat_result) -> None:
        """Refuse a dep or out that is neither a regular file nor a folder, or that leads out of the workspace
        through a link (an external dep, declared outside it, is refused behind any link)."""
        if not (S_ISDIR(st.st_mode) or S_ISREG(st.st_mode)):
            raise UserError(f"{base}: {_kind(st)}, not a regular file or folder: a2f hashes only those", code=2)
        real_root = _real_root(str(self.root))
        parent, name = os.path.split(full.rstrip("/"))
        real_parent = self._real_dirs.get(parent)
        if real_parent is None:
            real_parent = self._real_dirs.setdefault(parent, os.path.realpath(parent))
        link = S_ISLNK(os.lstat(full).st_mode)
        real = os.path.realpath(full) if link else os.path.join(real_parent, name)
        if external(base):
            if link or real != os.path.normpath(os.path.join(real_root, base)):
                raise UserError(f"{base}: an external dep behind a symlink: not followed (name its real path)", code=2)
        elif real != real_root and not real.startswith(real_root + os.sep):
            raise UserError(f"{base}: a symlink to {real}, outside the workspace: not followed (copy or mount the data "
                            "inside, or declare it as an external dep in dvc.yaml)", code=2)

    def known_folder(self, base: str, stamp: str) -> tuple[str, int, int] | None:
        """(hash, size, files) of a folder whose listing's stats are those recorded with them, else None."""
        with self._lock:
            entry = self._paths.get(base + "/")
        return (entry[1], entry[2], entry[3]) if _entry_ok(entry) and entry[0] == stamp else None

    def known_file(self, base: str, st: os.stat_result) -> tuple[str, int, int] | None:
        """(hash, size, 1) of a dep or out file whose stat is the one recorded with its hash, else None."""
        with self._lock:
            entry = self._paths.get(base)
        return (entry[3], st.st_size, 1) if _entry_ok(entry) and entry[:3] == _sig(st) else None

    def _remember(self, key: str, entry: list, newest_ns: int, stat_at_ns: int) -> None:
        """Keep a dep's or out's hash unless a file in it was written within the racy window before its stats were
        taken (then forget it)."""
        with self._lock:
            self._paths_dirty |= _keep(self._paths, key, entry, stat_at_ns - newest_ns > _RACY_NS)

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
        """Persist the caches that changed (atomically)."""
        for path, attr, dirty in ((self.path, "_file_entries", "_dirty"), (self.paths_path, "_paths", "_paths_dirty")):
            with self._lock:
                if not getattr(self, dirty):
                    continue
                blob = json.dumps({"version": CACHE_VERSION, "files": getattr(self, attr)}, separators=(",", ":")).encode()
                setattr(self, dirty, False)
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, blob, fsync=False)

    def forget(self, prefix: str) -> None:
        """Drop cached entries under a removed path (and folders' entries that listed it)."""
        prefix = prefix.rstrip("/")
        entries = self._entries
        with self._lock:
            for key in [k for k in entries if k == prefix or k.startswith(prefix + "/")]:
                del entries[key]
                self._dirty = True
            for key in [k for k in self._paths if _overlaps(k.rstrip("/"), prefix)]:
                del self._paths[key]
                self._paths_dirty = True


def _sig(st: os.stat_result) -> list[int]:
    """What a file is trusted by: size, mtime and inode."""
    return [st.st_size, st.st_mtime_ns, st.st_ino]


def _keep(table: dict[str, list], key: str, entry: list, trusted: bool) -> bool:
    """Store a cache entry when it can be trusted, else drop any older one; whether the table changed."""
    if trusted:
        table[key] = entry
        return True
    return table.pop(key, None) is not None


def _entry_ok(entry: object) -> bool:
    """Whether a path-cache entry has the four fields it is read for (a hand-edited file only misses)."""
    return isinstance(entry, list) and len(entry) == 4


def _overlaps(a: str, b: str) -> bool:
    """Whether one workspace-relative path is the other or inside it."""
    return a == b or a.startswith(b + "/") or b.startswith(a + "/")


def _read_cache(path: Path) -> dict[str, list]:
    """A cache file's entries, or none when it is missing, unreadable or of another version."""
    try:
        with _no_gc():
            doc = json.loads(path.read_bytes())
        if doc.get("version") == CACHE_VERSION and isinstance(doc.get("files"), dict):
            return doc["files"]
    except (OSError, ValueError, AttributeError):
        pass
    return {}


def listing_stamp(files: list[tuple[str, os.stat_result]]) -> str:
    """A digest of a folder's listing (in walk order, sorted or not) with each file's size, mtime and inode: equal
    stamps, equal contents (as far as the per-file cache can tell); a listing in another order only misses."""
    h = xxhash.xxh3_128("\0".join([sub for sub, _ in files]).encode())
    numbers = [x & _U64 for _, st in files for x in (st.st_size, st.st_mtime_ns, st.st_ino)]
    h.update(array("Q", numbers).tobytes())
    return h.hexdigest()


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


def walk(full: Path | str, rel: str, root: Path, ordered: bool = True) -> list[tuple[str, os.stat_result]]:
    """(relative path, stat) of every file under a folder, sorted (or in the file system's listing order, which
    stays the same while a folder is unchanged), skipping runner temp entries.

    Links to folders are followed only inside the workspace, and a link back into a folder already on
    the way down is a loop: both are a one-line UserError naming the link. Only links are resolved: a
    plain folder's real path is its parent's plus its name.
    """
    real_root = _real_root(str(root))
    outside = external(rel)
    stack: list[tuple[str, str, tuple[str, ...] | None]] = [(str(full), rel, None)]  # real paths found when needed
    found: list[tuple[str, os.stat_result]] = []
    while stack:
        path, relp, above = stack.pop()
        fd = os.open(path, _DIR_FLAGS)  # entries stat'ed relative to their folder (fstatat): no path lookup per file
        try:
            with os.scandir(fd) as it:
                folders = _scan(it, relp + "/", found, path, real_root, outside)
        finally:
            os.close(fd)
        for name, sub, is_link in folders:
            if above is None:  # the top folder's real path, needed only once it has a folder inside
                above = (os.path.realpath(path),)
            entry_path = os.path.join(path, name)
            real = os.path.realpath(entry_path) if is_link else os.path.join(above[-1], name)
            if is_link:
                _check_link(sub, real, real_root, outside)
                if any(a == real or a.startswith(real + os.sep) for a in above):  # leads to itself or above
                    raise UserError(f"{sub}: a symlink loop (it leads back to {os.path.relpath(real, real_root)})", code=2)
            stack.append((entry_path, sub, (*above, real)))
    if ordered:
        found.sort(key=_first)
    return found


def _scan(it, prefix: str, found: list, folder: str, real_root: str, outside: bool) -> list[tuple[str, str, bool]]:
    """Add one folder's regular files (path, stat) to `found`; its sub-folders as (name, path, is a link). Anything
    else (a FIFO, a device, a socket, a link to one or out of the workspace) is a one-line UserError naming it."""
    add = found.append
    folders = []
    for entry in it:
        name = entry.name
        if name.endswith(_SKIP):
            continue
        if not entry.is_dir():
            try:
                st = entry.stat()
            except FileNotFoundError:
                continue  # a dangling link: nothing to hash
            if not S_ISREG(st.st_mode):
                raise UserError(f"{prefix + name}: {_kind(st)}, not a regular file or folder: a2f hashes only those", code=2)
            if entry.is_symlink():
                _check_link(prefix + name, os.path.realpath(os.path.join(folder, name)), real_root, outside)
            add((prefix + name, st))
        else:
            folders.append((name, prefix + name, entry.is_symlink()))
    return folders


def _check_link(sub: str, real: str, real_root: str, outside: bool) -> None:
    """Refuse a link inside a dep or out that leads out of the workspace (or any link inside an external dep)."""
    if outside:
        raise UserError(f"{sub}: a symlink inside an external dep: not followed (a2f reads external deps as they lie)", code=2)
    if real != real_root and not real.startswith(real_root + os.sep):
        raise UserError(f"{sub}: a symlink to {real}, outside the workspace: not followed (copy or mount the data inside)", code=2)


def _kind(st: os.stat_result) -> str:
    """What a non-regular file is, in words."""
    import stat as S

    for test, word in ((S.S_ISFIFO, "a FIFO"), (S.S_ISCHR, "a character device"), (S.S_ISBLK, "a block device"),
                       (S.S_ISSOCK, "a socket")):
        if test(st.st_mode):
            return word
    return "a special file"
