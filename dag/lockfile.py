"""pipelines.lock: what each stage and item last ran with (DVC-lock-like YAML), written atomically."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import SpecError
from .fsutil import atomic_write_bytes

LOCK_FILE = "pipelines.lock"
SCHEMA = 1
VOLATILE = ("finished", "duration_s")  # fields that differ between identical runs


class Lockfile:
    """Entries keyed by stage, then by item key ('' for a stage without foreach)."""

    def __init__(self, root: Path) -> None:
        self.path = root / LOCK_FILE
        self.stages: dict[str, dict[str, dict[str, Any]]] = {}
        if not self.path.is_file():
            return
        try:
            doc = yaml.load(self.path.read_text(encoding="utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            raise SpecError(f"{LOCK_FILE}: unreadable ({str(exc).splitlines()[0]}); delete it to rebuild everything") from None
        if not isinstance(doc, dict) or doc.get("schema") != SCHEMA or not isinstance(doc.get("stages", {}), dict):
            raise SpecError(f"{LOCK_FILE}: unknown layout (schema {doc.get('schema') if isinstance(doc, dict) else '?'}); delete it to rebuild everything")
        for name, body in (doc.get("stages") or {}).items():
            if isinstance(body, dict) and "items" in body:
                self.stages[name] = {str(k): v for k, v in (body["items"] or {}).items()}
            elif isinstance(body, dict):
                self.stages[name] = {"": body}

    def get(self, stage: str, key: str | None) -> dict[str, Any] | None:
        """The entry of one item, or None."""
        return self.stages.get(stage, {}).get(key or "")

    def set(self, stage: str, key: str | None, entry: dict[str, Any], foreach: bool) -> None:
        """Record an item's entry (in memory; call save())."""
        items = self.stages.setdefault(stage, {})
        if not foreach:
            items.clear()
        items[key or ""] = entry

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
        dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
        text = yaml.dump(self.to_doc(order), Dumper=dumper, sort_keys=False, default_flow_style=False, width=200)
        atomic_write_bytes(self.path, text.encode("utf-8"), fsync=True)
