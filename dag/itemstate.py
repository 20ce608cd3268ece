"""Each item's state from the records alone (lock, failure record, hash cache): done, stale with why, failed, not run.

Nothing is rehashed: a file whose stat no longer matches the hash cache counts as changed, which `a2f status`
(hashing it) may later find it is not.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import failures
from .codever import code_hash
from .hashing import HashCache, PathHash
from .lockfile import Lockfile
from .spec import Item, Pipeline, expand

UNHASHED = "changed-since-hashed"


@dataclass(frozen=True)
class ItemState:
    """One item: state is done | stale | failed | not run; why says what changed or the error."""

    state: str
    why: str = ""


class _PeekCache(HashCache):
    """Hashes from the cache only: a file whose stat changed is never read, its hash is a marker."""

    def file_hash(self, rel: str, st: os.stat_result) -> str:
        entry = self._entries.get(rel)
        if entry is not None and entry[:3] == [st.st_size, st.st_mtime_ns, st.st_ino]:
            return entry[3]
        return f"{UNHASHED}:{rel}"

    def save(self) -> None:  # never writes
        return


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
        self.cache = _PeekCache(root)
        self._code: dict[str, str | None] = {}
        self.produced: dict[str, str] = {}
        for items in self.lock.stages.values():
            for entry in items.values():
                for out in entry.get("outs") or []:
                    if isinstance(out, dict) and isinstance(out.get("path"), str):
                        self.produced[out["path"]] = out.get("hash")

    def stage(self, name: str) -> dict[str, ItemState]:
        """State of every item of one stage, by item key ('' without foreach)."""
        out: dict[str, ItemState] = {}
        fails = self.failed.get(name, {})
        for item in expand(self.pipeline, self.pipeline.stages[name]):
            key = item.key or ""
            entry = self.lock.get(name, item.key)
            if key in fails:
                out[key] = ItemState("failed", str(fails[key].get("error", "")))
            elif entry is None:
                out[key] = ItemState("not run")
            else:
                why = self._reasons(item, entry)
                out[key] = ItemState("stale", "; ".join(why)) if why else ItemState("done")
        return out

    def _hash(self, rel: str) -> PathHash:
        return PathHash(rel, self.produced[rel]) if rel in self.produced and (self.root / rel).exists() else self.cache.hash_path(rel)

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
        recorded = {d.get("path"): d.get("hash") for d in entry.get("deps") or []}
        for dep in item.deps:
            now = self._hash(dep)
            if now.hash is None:
                why.append(f"dep {dep} missing")
            elif recorded.get(dep) != now.hash:
                why.append(f"dep {dep} changed")
        outs = {o.get("path"): o.get("hash") for o in entry.get("outs") or []}
        for out in item.outs:
            now = self.cache.hash_path(out)
            if now.hash is None:
                why.append(f"out {out} missing")
            elif outs.get(out) != now.hash:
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
