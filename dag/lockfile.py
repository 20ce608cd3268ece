"""pipelines.lock: what each stage and item last ran with (DVC-lock-like YAML), written atomically.

A run records each finished item at once in a journal (`.a2f/lock.journal`, one JSON line, fsynced: constant
cost per item) and rewrites the whole YAML when a stage ends, every 30 s, and when the run ends; every reader of
the lock applies the journal, so an item is never lost to a crash and the run's cost stays linear in its items.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError, SpecError
from . import durable, yamlio
from .fsutil import atomic_write_bytes

LOCK_FILE = "pipelines.lock"
MAX_LOCK_BYTES = 1 << 30  # the lock is a2f's own record, but a clone may bring any file under its name
SCHEMA = 1
VOLATILE = ("finished", "duration_s")  # fields that differ between identical runs
MIRROR = Path(".a2f") / "lock.json"  # the lock as JSON, keyed by the lock's stat: read ~20x faster than the YAML
JOURNAL = Path(".a2f") / "lock.journal"  # entries recorded since the YAML was last written, keyed by its stat


def _sig(st: os.stat_result) -> list[int]:
    return [st.st_size, st.st_mtime_ns, st.st_ino]


def _read_mirror(root: Path, st: os.stat_result) -> dict | None:
    try:
        doc = json.loads((root / MIRROR).read_bytes())
    except (OSError, ValueError):
        return None
    return doc.get("lock") if isinstance(doc, dict) and doc.get("sig") == _sig(st) else None


def _write_mirror(root: Path, st: os.stat_result, doc: dict) -> None:
    try:
        blob = json.dumps({"sig": _sig(st), "lock": doc}, separators=(",", ":"))
        if json.loads(blob)["lock"] != doc:
            return  # a value JSON cannot carry as YAML does (a date, an int key): no mirror
        (root / MIRROR).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(root / MIRROR, blob.encode(), fsync=False)
    except (OSError, TypeError, ValueError):
        pass  # only a cache: the YAML stays the record


def _share_code_files(doc: dict) -> set[int]:
    """Make entries with the same code version share one `code.files` mapping; the ids of those shared.

    The lock's only YAML anchors are these, whatever objects happened to be shared in memory, so the same
    entries give the same bytes however they were loaded (from the YAML or from its JSON mirror).
    """
    seen: dict[str, dict] = {}
    for body in doc["stages"].values():
        for entry in (body.get("items") or {"": body}).values() if isinstance(body, dict) else ():
            code = entry.get("code") if isinstance(entry, dict) else None
            if isinstance(code, dict) and isinstance(code.get("files"), dict) and isinstance(code.get("hash"), str):
                first = seen.setdefault(code["hash"], code["files"])
                if first == code["files"]:
                    code["files"] = first
    return {id(files) for files in seen.values()}


def _dumper(shared: set[int]):
    base = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

    class Dumper(base):  # type: ignore[misc, valid-type]
        def ignore_aliases(self, data):
            return id(data) not in shared

    return Dumper


class Lockfile:
    """Entries keyed by stage, then by item key ('' for a stage without foreach)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.path = root / LOCK_FILE
        self.stages: dict[str, dict[str, dict[str, Any]]] = {}
        self._base: list[int] | None = None  # the stat of the YAML the journal builds on (None: no lock file yet)
        self._journal_lines = 0
        self.saved_at = time.monotonic()  # when the YAML was last written by this process (or read)
        try:
            st = self.path.stat()
        except OSError:
            self._replay()
            return
        doc = _read_mirror(root, st)
        if doc is None:
            try:
                doc = yamlio.load_file(self.path, LOCK_FILE, max_bytes=MAX_LOCK_BYTES)
            except InputError as exc:
                raise SpecError(f"{exc}; delete it to rebuild everything") from None
            if isinstance(doc, dict) and doc.get("schema") == SCHEMA:
                _write_mirror(root, st, doc)
        if not isinstance(doc, dict) or doc.get("schema") != SCHEMA or not isinstance(doc.get("stages", {}), dict):
            raise SpecError(f"{LOCK_FILE}: unknown layout (schema {doc.get('schema') if isinstance(doc, dict) else '?'}); delete it to rebuild everything")
        for name, body in (doc.get("stages") or {}).items():
            if isinstance(body, dict) and "items" in body:
                self.stages[name] = {str(k): v for k, v in (body["items"] or {}).items()}
            elif isinstance(body, dict):
                self.stages[name] = {"": body}
        self._base = _sig(st)
        self._replay()

    def get(self, stage: str, key: str | None) -> dict[str, Any] | None:
        """The entry of one item, or None."""
        return self.stages.get(stage, {}).get(key or "")

    def set(self, stage: str, key: str | None, entry: dict[str, Any], foreach: bool) -> None:
        """Record an item's entry (in memory; call save())."""
        items = self.stages.setdefault(stage, {})
        if not foreach:
            items.clear()
        items[key or ""] = entry

    def _replay(self) -> None:
        """Apply the journal's entries that build on this YAML (a torn last line is a crash mid-append: skipped)."""
        try:
            lines = (self.root / JOURNAL).read_bytes().splitlines()
        except OSError:
            return
        for raw in lines:
            try:
                rec = json.loads(raw)
            except ValueError:
                break
            if not isinstance(rec, dict) or rec.get("base") != self._base:
                return  # written against an older YAML, which a later save already holds
            if rec.get("op") == "set":
                self.set(rec["stage"], rec["key"], rec["entry"], rec["foreach"])
            elif rec.get("op") == "drop":
                self.drop(rec["stage"], rec["key"])
            self._journal_lines += 1

    def record(self, stage: str, key: str | None, entry: dict[str, Any], foreach: bool) -> bool:
        """Set an item's entry and journal it durably at once; False when the entry cannot go through JSON as it is
        (then call save())."""
        self.set(stage, key, entry, foreach)
        rec = {"base": self._base, "op": "set", "stage": stage, "key": key, "entry": entry, "foreach": foreach}
        try:
            line = json.dumps(rec, separators=(",", ":"), ensure_ascii=False)
            if json.loads(line) != rec:
                return False
        except (TypeError, ValueError):
            return False
        durable.append_line(self.root / JOURNAL, line)
        self._journal_lines += 1
        return True

    @property
    def pending(self) -> int:
        """Journal lines not yet in the YAML."""
        return self._journal_lines

    def drop(self, stage: str, key: str | None) -> None:
        """Forget an item."""
        self.stages.get(stage, {}).pop(key or "", None)
        if stage in self.stages and not self.stages[stage]:
            del self.stages[stage]

    def to_doc(self, order: list[str]) -> dict[str, Any]:
        """Lock-file document with stages in pipeline order."""
        out: dict[str, Any] = {}
        for name in order + sorted(set(self.stages) - set(order)):
            items = self.stages.get(name)
            if not items:
                continue
            if list(items) == [""]:
                out[name] = items[""]
            else:
                out[name] = {"items": {k: items[k] for k in sorted(items)}}
        return {"schema": SCHEMA, "stages": out}

    def save(self, order: list[str]) -> None:
        """Write the lock atomically (temp file, fsync, rename)."""
        doc = self.to_doc(order)
        text = yaml.dump(doc, Dumper=_dumper(_share_code_files(doc)), sort_keys=False, default_flow_style=False, width=200)
        atomic_write_bytes(self.path, text.encode("utf-8"), fsync=True)
        st = self.path.stat()
        _write_mirror(self.root, st, doc)
        self._base = _sig(st)  # a journal line from now on builds on this YAML; older lines no longer apply
        try:
            (self.root / JOURNAL).unlink()
        except FileNotFoundError:
            pass
        self._journal_lines = 0
        self.saved_at = time.monotonic()

    def settle(self, order: list[str]) -> None:
        """Fold a journal left by an earlier run (a crash) into the YAML, so this run's journal starts clean."""
        if (self.root / JOURNAL).exists():
            self.save(order)
