"""What a `call` stage receives besides its params: paths, item, logging and progress."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from . import faults


@dataclass
class StageContext:
    """Paths are absolute; `outs` are temporary paths renamed into place when the stage returns."""

    root: Path
    stage: str
    item: str | None
    deps: list[Path]
    outs: list[Path]
    declared_outs: list[str]
    jobs: int = 1
    log: logging.Logger = field(default_factory=lambda: logging.getLogger("a2f.stage"))
    _report: Callable[[dict[str, Any]], None] | None = None
    _last: float = 0.0

    @property
    def item_name(self) -> str | None:
        """Last path part of the item (the take id for `raw/*/*/` items)."""
        return None if self.item is None else self.item.rstrip("/").rsplit("/", 1)[-1]

    def out(self, declared: str) -> Path:
        """Temporary path standing for a declared out (with ${item} already expanded)."""
        key = declared.rstrip("/")
        for name, path in zip(self.declared_outs, self.outs):
            if name.rstrip("/") == key:
                return path
        raise KeyError(f"'{declared}' is not an out of stage '{self.stage}' (outs: {', '.join(self.declared_outs)})")

    def progress(self, done: float, total: float | None = None, unit: str = "it", force: bool = False) -> None:
        """Report progress inside this item (shown with rate and ETA); cheap to call often."""
        faults.point(f"progress:{self.stage}")
        now = time.monotonic()
        if self._report is None or (not force and now - self._last < 0.5 and (total is None or done < total)):
            return
        self._last = now
        self._report({"done": done, "total": total, "unit": unit})
