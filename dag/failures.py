"""The record of items whose last run failed (`.a2f/failures.json`): what `a2f takes` shows as failed."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from . import durable

FILE = Path(".a2f") / "failures.json"
VERSION = 1


def load(root: Path) -> dict[str, dict[str, dict[str, Any]]]:
    """Failures by stage and item key ('' for a stage without foreach); {} when none or unreadable."""
    try:
        doc = json.loads((root / FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return doc.get("stages", {}) if isinstance(doc, dict) and doc.get("version") == VERSION else {}


class Failures:
    """The failure record of one run, written whenever it changes."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.stages = load(root)

    def failed(self, stage: str, key: str | None, error: str, log: str) -> None:
        """Record that an item failed with its one-line error and workspace-relative log."""
        self.stages.setdefault(stage, {})[key or ""] = {"error": error, "log": log, "at": time.strftime("%Y-%m-%dT%H:%M:%S")}
        self._save()

    def succeeded(self, stage: str, key: str | None) -> None:
        """Forget an item's failure once it has run to the end."""
        if self.stages.get(stage, {}).pop(key or "", None) is not None:
            if not self.stages[stage]:
                del self.stages[stage]
            self._save()

    def _save(self) -> None:
        (self.root / FILE).parent.mkdir(parents=True, exist_ok=True)
        durable.write_text(self.root / FILE, json.dumps({"version": VERSION, "stages": self.stages}, indent=1, sort_keys=True) + "\n",
                           sync=False)
