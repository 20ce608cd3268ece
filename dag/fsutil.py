"""File-system moves that keep outputs whole: atomic writes, temp outs, swap-in, set-aside and recovery."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from . import durable
from .errors import UserError

TMP = ".a2f-tmp"
OLD = ".a2f-old"
BAK = ".a2f-bak"


def state_dir(root: Path) -> Path:
    """The workspace's `.a2f/` folder, refused (one line) when it is a symlink or not a folder: a2f's records and
    caches are written only inside the workspace."""
    path = root / ".a2f"
    if path.is_symlink():
        raise UserError(f"{path}: a symlink (to {os.readlink(path)}): a2f keeps its state inside the workspace; "
                        "remove the link", code=2)
    if path.exists() and not path.is_dir():
        raise UserError(f"{path}: not a folder: a2f keeps its state there; move it aside", code=2)
    return path


def atomic_write_bytes(path: Path, data: bytes, fsync: bool = True) -> None:
    """Write `data` to `path` so readers see old or new, never half (durable unless `fsync` is False)."""
    durable.write_bytes(path, data, sync=fsync)


def sibling(root: Path, rel: str, suffix: str) -> Path:
    """A hidden path next to out `rel` (e.g. `aligned/.F1.a2f-tmp`)."""
    full = root / rel.rstrip("/")
    return full.with_name(f".{full.name}{suffix}")


def remove(path: Path) -> None:
    """Remove a file, link or folder if it exists."""
    if path.is_symlink() or path.is_file():
        path.unlink()
    elif path.is_dir():
        shutil.rmtree(path)


def prepare_tmp_out(root: Path, rel: str) -> Path:
    """A fresh temporary path for out `rel`: an empty folder for 'dir/' outs, a free file path else."""
    tmp = sibling(root, rel, TMP)
    remove(tmp)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    if rel.endswith("/"):
        tmp.mkdir()
    return tmp


def commit_out(root: Path, rel: str) -> bool:
    """Swap a finished temp out into place durably (its bytes, then the rename, are on disk before the lock
    entry that vouches for them is written); False when the stage did not produce it."""
    tmp = sibling(root, rel, TMP)
    if not (tmp.exists() or tmp.is_symlink()):
        return False
    durable.sync_tree(tmp)
    final = root / rel.rstrip("/")
    old = sibling(root, rel, OLD)
    remove(old)
    if final.exists() or final.is_symlink():
        os.replace(final, old)
    os.replace(tmp, final)
    durable.sync_dir(final.parent)
    remove(old)
    return True


def sync_out(root: Path, rel: str) -> None:
    """Make an out written in place (by a cmd stage) durable before its lock entry."""
    final = root / rel.rstrip("/")
    if final.exists() and not final.is_symlink():
        durable.sync_tree(final)
        durable.sync_dir(final.parent)


def set_aside(root: Path, rel: str) -> None:
    """Move an existing out away before a cmd stage runs, so it can be restored on failure."""
    final = root / rel.rstrip("/")
    bak = sibling(root, rel, BAK)
    remove(bak)
    if final.exists() or final.is_symlink():
        os.replace(final, bak)


def keep_aside(root: Path, rel: str) -> None:
    """Copy an existing out aside and leave it in place (a persisted out: the cmd reads or extends it), so that a
    failure can still put the previous one back."""
    final = root / rel.rstrip("/")
    bak = sibling(root, rel, BAK)
    remove(bak)
    if final.is_dir() and not final.is_symlink():
        shutil.copytree(final, bak, symlinks=True)
    elif final.exists() or final.is_symlink():
        shutil.copy2(final, bak, follow_symlinks=False)


def restore(root: Path, rel: str) -> None:
    """Put a set-aside out back, dropping whatever the failed stage left."""
    final = root / rel.rstrip("/")
    bak = sibling(root, rel, BAK)
    if bak.exists() or bak.is_symlink():
        remove(final)
        os.replace(bak, final)


def discard_aside(root: Path, rel: str) -> None:
    """Drop the set-aside copy after a cmd stage succeeded."""
    remove(sibling(root, rel, BAK))


def recover(root: Path, rel: str) -> str | None:
    """Undo what an interrupted run left around out `rel`; says what it did, or None."""
    final = root / rel.rstrip("/")
    did = None
    tmp, old, bak = (sibling(root, rel, s) for s in (TMP, OLD, BAK))
    if tmp.exists() or tmp.is_symlink():
        remove(tmp)
        did = "removed unfinished output"
    if old.exists() or old.is_symlink():
        if final.exists():
            remove(old)
        else:
            os.replace(old, final)
            did = "restored previous output"
    if bak.exists() or bak.is_symlink():
        remove(final)
        os.replace(bak, final)
        did = "restored previous output"
    return did


def leftovers(root: Path, template: str, depth: int = 4) -> list[str]:
    """Outs of a templated out path (`imported/${item}/`) that have a temp, old or set-aside sibling, found by
    walking the template's fixed leading folders; hidden folders are not entered."""
    fixed = []
    for part in template.rstrip("/").split("/"):
        if "${" in part:
            break
        fixed.append(part)
    base = root.joinpath(*fixed) if fixed else root
    found: list[str] = []

    def walk(folder: Path, level: int) -> None:
        try:
            entries = list(os.scandir(folder))
        except OSError:
            return
        for entry in entries:
            name = entry.name
            suffix = next((s for s in (TMP, OLD, BAK) if name.startswith(".") and name.endswith(s)), None)
            if suffix:
                rel = (Path(entry.path).parent / name[1:-len(suffix)]).relative_to(root).as_posix()
                found.append(rel + ("/" if template.endswith("/") else ""))
            elif level < depth and not name.startswith(".") and entry.is_dir(follow_symlinks=False):
                walk(Path(entry.path), level + 1)

    if base.is_dir():
        walk(base, 1)
    return sorted(found)


def inside(root: Path, rel: str) -> bool:
    """Whether `rel` resolves (through links) to a place inside the workspace."""
    real_root = os.path.realpath(root)
    target = os.path.realpath(root / rel.rstrip("/"))
    return target == real_root or target.startswith(real_root + os.sep)


def prune_empty_parents(root: Path, rel: str) -> None:
    """Remove folders left empty above out `rel` (made for its temp path), up to the workspace."""
    parent = (root / rel.rstrip("/")).parent
    while parent != root and root in parent.parents:
        try:
            parent.rmdir()
        except OSError:
            return
        parent = parent.parent
