"""The one durable-write helper: every file or folder a2f writes lands whole (temp name, fsync, rename, fsync folder).

A reader sees the old or the new version, never half of one; after a power loss a rename that returned is on
disk together with the bytes it names, so a lock entry written later never vouches for data that is gone.
"""

from __future__ import annotations

import errno
import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

TMP_MARK = ".a2f-w"  # hidden temp siblings carry this mark; globs of stages never match hidden names


def sync_dir(folder: Path) -> None:
    """Fsync a folder, so the names created, renamed or removed in it are durable."""
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def sync_tree(path: Path) -> None:
    """Fsync a file, or every file and folder under a folder (links are not followed)."""
    if path.is_symlink():
        return
    if path.is_file():
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        return
    for here, dirs, files in os.walk(path, followlinks=False):
        for name in files:
            full = os.path.join(here, name)
            if not os.path.islink(full):
                fd = os.open(full, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
        sync_dir(Path(here))


def temp_sibling(path: Path) -> Path:
    """A hidden temporary name beside `path`, private to this process, ending in the same suffix (writers that
    pick a format by suffix, such as video writers, see the real one)."""
    return path.with_name(f".{path.name}.{os.getpid()}{TMP_MARK}{path.suffix}")


def _discard(tmp: Path) -> None:
    if tmp.is_dir() and not tmp.is_symlink():
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        tmp.unlink(missing_ok=True)


@contextmanager
def replacing(path: Path, folder: bool = False, sync: bool = True) -> Iterator[Path]:
    """Yield a temporary path (an empty folder with `folder`) to write into; on success it replaces `path`
    durably, on any error it is removed and `path` is left as it was."""
    path = Path(path)
    tmp = temp_sibling(path)
    _discard(tmp)
    path.parent.mkdir(parents=True, exist_ok=True)
    if folder:
        tmp.mkdir()
    try:
        yield tmp
        if sync:
            sync_tree(tmp)
        if folder and path.is_dir() and not path.is_symlink():
            old = path.with_name(f".{path.name}.{os.getpid()}.a2f-old")
            _discard(old)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
        if sync:
            sync_dir(path.parent)
    except BaseException:
        _discard(tmp)
        raise


def write_bytes(path: Path, data: bytes, sync: bool = True) -> None:
    """Write `data` to `path` durably and atomically."""
    with replacing(Path(path), sync=sync) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def write_text(path: Path, text: str, sync: bool = True) -> None:
    """Write UTF-8 `text` (newlines as given) to `path` durably and atomically."""
    write_bytes(path, text.encode("utf-8"), sync=sync)


def append_line(path: Path, line: str) -> None:
    """Append one line to a journal durably: written whole or, if torn by a crash, recognisable as the last line."""
    path = Path(path)
    new = not path.exists()
    if new:
        path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "ab") as fh:
        fh.write((line.rstrip("\n") + "\n").encode("utf-8"))
        fh.flush()
        os.fsync(fh.fileno())
    if new:
        sync_dir(path.parent)


@contextmanager
def placing_once(path: Path, theirs_ok: bool = True) -> Iterator[Path]:
    """Yield an empty temporary folder to fill; on success it becomes `path` durably, unless another process placed
    `path` first (then ours is discarded: content-addressed folders, such as a cache keyed by a hash, are equal;
    with `theirs_ok=False` that is a FileExistsError instead: a record folder never replaces one that exists)."""
    path = Path(path)
    tmp = temp_sibling(path)
    _discard(tmp)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp.mkdir()
    try:
        yield tmp
        sync_tree(tmp)
        try:
            os.rename(tmp, path)  # never replaces a folder that has files in it
        except OSError:
            if not path.is_dir():
                raise
            if not theirs_ok:
                raise FileExistsError(errno.EEXIST, "exists", str(path)) from None
            _discard(tmp)  # placed by another process meanwhile
            return
        sync_dir(path.parent)
    except BaseException:
        _discard(tmp)
        raise


def exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one step (Linux renameat2 RENAME_EXCHANGE); False where the system cannot."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextmanager
def swapping(path: Path) -> Iterator[Path]:
    """Yield an empty temporary folder beside the folder `path`; on success the two swap in one step (a reader
    sees the whole old folder or the whole new one), the old one is removed; on any error `path` stays as it was."""
    path = Path(path)
    tmp = temp_sibling(path)
    _discard(tmp)
    tmp.mkdir()
    try:
        yield tmp
        sync_tree(tmp)
        if not exchange(tmp, path):  # no atomic swap here: the two renames of `replacing`
            old = path.with_name(f".{path.name}.{os.getpid()}.a2f-old")
            _discard(old)
            os.replace(path, old)
            try:
                os.replace(tmp, path)
            except BaseException:
                os.replace(old, path)
                raise
            tmp = old
        sync_dir(path.parent)
    except BaseException:
        _discard(tmp)
        raise
    _discard(tmp)  # the old folder, now under the temporary name
