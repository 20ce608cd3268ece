"""Each item's state from the records (lock, failure record, hash cache): done, stale with why, failed, not run.

Files are read only when a stat says one may have changed since its item ran (see _Peek); nothing is cached.
"""

from __future__ import annotations

import functools
import os
import stat
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any


from . import failures
from .codever import code_hash
from .hashing import HashCache, folder_hash
from .lockfile import Lockfile
from .spec import Item, Pipeline, expand


@dataclass(frozen=True)
class ItemState:
    """One item: state is done | stale | failed | not run; why says what changed or the error."""

    state: str
    why: str = ""


class _Peek(HashCache):
    """Whether a dep or out still is what an entry recorded, from stats where they can vouch for it.

    With every file's stat matching its hash-cache entry, the recorded hash is compared exactly. Otherwise (files
    hashed within the racy window at commit are not cached, a copied workspace has new inodes) the path counts
    as unchanged when its file count and size are as recorded and no file is newer than the entry's run; a file
    that is newer sends every uncached file of the path to be read and hashed, so a clock step or a touched file is
    never reported as a modified out; a file that vanishes or cannot be read meanwhile (a run replacing it) counts as
    changed.
    """

    def unchanged(self, rel: str, recorded: dict, since_ns: int) -> bool | None:
        """True/False, or None when the path is missing."""
        base = rel.rstrip("/")
        full = os.path.join(self.root_s, base)
        try:
            st = os.stat(full)
        except OSError:
            return None
        is_dir = stat.S_ISDIR(st.st_mode)
        files, _, known = self.lookup(full, base, st)
        if known is not None:  # the stats are those its hash was taken with
            return (known[0], known[1], known[2]) == (recorded.get("hash"), int(recorded.get("size", -1)),
                                                      int(recorded.get("nfiles", 1)))
        pairs, size, missing = self._cached_digests(files)
        if len(files) != int(recorded.get("nfiles", 1) if is_dir else 1) or size != int(recorded.get("size", -1)):
            return False
        if missing and all(fst.st_mtime_ns <= since_ns for _, fst in files):
            return True  # nothing written since the entry's run
        try:
            for i in missing:  # a file newer than the run (or the clock stepped back): its bytes decide, never its stat
                pairs[i] = (files[i][0], self.file_hash(*files[i]))
        except OSError:
            return False  # removed or unreadable since the walk: not what the entry recorded
        return (folder_hash(base, pairs) if is_dir else pairs[0][1]) == recorded.get("hash")

    @property
    def root_s(self) -> str:
        return str(self.root)

    def save(self) -> None:  # never writes
        return


@functools.lru_cache(maxsize=4096)
def _finished_ns(text: str) -> int:
    try:
        return int((time.mktime(time.strptime(text, "%Y-%m-%dT%H:%M:%S")) + 1) * 1e9)
    except (ValueError, OverflowError):
        return 0


def _since_ns(entry: dict) -> int:
    """The entry's finish time (local, whole seconds) plus a second, in ns; 0 when unknown."""
    return _finished_ns(str(entry.get("finished")))


def per_item_stages(pipeline: Pipeline) -> list[str]:
    """Stages with one item per value whose outs name the item (the per-take stages of a2f's pipeline)."""
    return [n for n, st in pipeline.stages.items()
            if st.foreach is not None and st.foreach.kind != "call" and any("${item}" in o for o in st.outs)]


class States:
    """Item states of a workspace, computed lazily per stage."""

    def __init__(self, root: Path, pipeline: Pipeline) -> None:
        self.root, self.pipeline = root, pipeline
        self.lock = Lockfile(root)
        self.failed = failures.load(root)
        self.cache = _Peek(root)
        self._code: dict[str, str | None] = {}
        self._globbed: dict[str, list[str]] = {}
        self.produced: dict[str, str] = {}  # out path -> hash its producing item recorded
        for items in self.lock.stages.values():
            for entry in items.values():
                for out in entry.get("outs") or []:
                    if isinstance(out, dict) and isinstance(out.get("path"), str):
                        self.produced[out["path"]] = out.get("hash")

    def stage(self, name: str, only: set[str] | None = None) -> dict[str, ItemState]:
        """State of every item of one stage (or of the keys in `only`), by item key ('' without foreach)."""
        out: dict[str, ItemState] = {}
        fails = self.failed.get(name, {})
        for item in expand(self.pipeline, self.pipeline.stages[name], self._globbed):
            key = item.key or ""
            if only is not None and key not in only:
                continue
            entry = self.lock.get(name, item.key)
            if key in fails:
                out[key] = ItemState("failed", str(fails[key].get("error", "")))
            elif entry is None:
                out[key] = ItemState("not run")
            else:
                why = self._reasons(item, entry)
                out[key] = ItemState("stale", "; ".join(why)) if why else ItemState("done")
        return out

    def _reasons(self, item: Item, entry: dict[str, Any]) -> list[str]:
        why = []
        if entry.get("definition") != item.definition_hash():
            why.append("stage definition changed")
        if item.call:
            if item.call not in self._code:
                self._code[item.call] = code_hash(item.call, self.root)[0]
            if (entry.get("code") or {}).get("hash") != self._code[item.call]:
                why.append("code changed")
        old = entry.get("params") or {}
        for key in item.params:
            value = _param(self.pipeline.params, key)
            if old.get(key, _ABSENT) != value:
                why.append(f"param {key} changed")
        since = _since_ns(entry)
        deps = {d.get("path"): d for d in entry.get("deps") or [] if isinstance(d, dict)}
        for dep in item.deps:
            rec = deps.get(dep) or {}
            if dep in self.produced:  # an upstream item's out: its lock entry says what it is now
                same = self.produced[dep] == rec.get("hash") if os.path.exists(os.path.join(self.cache.root_s, dep)) else None
            else:
                same = self.cache.unchanged(dep, rec, since)
            if same is None:
                why.append(f"dep {dep} missing")
            elif not same:
                why.append(f"dep {dep} changed")
        outs = {o.get("path"): o for o in entry.get("outs") or [] if isinstance(o, dict)}
        for out in item.outs:
            same = self.cache.unchanged(out, outs.get(out) or {}, since)
            if same is None:
                why.append(f"out {out} missing")
            elif not same:
                why.append(f"out {out} modified")
        return why


_ABSENT = object()


def _param(params: dict, dotted: str) -> Any:
    node: Any = params
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return _ABSENT
        node = node[part]
    return node
