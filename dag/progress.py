"""Console output of a run: one progress line per stage and item (done/total, rate, ETA), a timing table."""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, TextIO

from .errors import printable


def fmt_seconds(s: float) -> str:
    """Short human duration."""
    if s < 60:
        return f"{s:.1f}s"
    if s < 3600:
        return f"{int(s // 60)}m{int(s % 60):02d}s"
    return f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m"


@dataclass
class StageStats:
    """Counters and timing of one stage in this run."""

    name: str
    total: int = 0
    ran: int = 0
    failed: int = 0
    up_to_date: int = 0
    removed: int = 0
    retried: int = 0  # tasks resubmitted after their worker or node was lost (Ray)
    peak_rss_mb: float = 0.0  # the largest peak resident memory of one item
    start: float | None = None
    end: float | None = None
    busy: float = 0.0
    running: dict[str, dict[str, Any]] = field(default_factory=dict)


class Console:
    """Thread-safe progress printer: redraws one line on a terminal, prints events otherwise."""

    def __init__(self, stream: TextIO | None = None, quiet: bool = False) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() and os.environ.get("TERM") != "dumb"  # else: one line per event, no redraws
        self.color = self.tty and not os.environ.get("NO_COLOR")  # https://no-color.org
        self.quiet = quiet
        self.stats: dict[str, StageStats] = {}
        self._lock = threading.Lock()
        self._line_len = 0
        self._last_draw = 0.0

    def _write(self, text: str) -> None:
        if self.quiet:
            return
        if self.tty and self._line_len:
            self.stream.write("\r" + " " * self._line_len + "\r")
            self._line_len = 0
        self.stream.write(text + "\n")
        self.stream.flush()

    def info(self, text: str) -> None:
        """A plain line (whatever names it holds shown escaped, so that it stays one line)."""
        with self._lock:
            self._write(printable(text))

    def block(self, text: str) -> None:
        """Lines made by this console (the timing table), whose names are escaped already."""
        with self._lock:
            self._write(text)

    def stage_begin(self, name: str, to_run: int, total: int, removed: int) -> None:
        """A stage starts with `to_run` of `total` items stale."""
        with self._lock:
            st = self.stats.setdefault(name, StageStats(name))
            st.total, st.up_to_date, st.removed = total, total - to_run, removed
            st.start = time.monotonic()
            if to_run:
                extra = f" ({st.up_to_date} up to date)" if st.up_to_date else ""
                self._write(f"stage {printable(name)}: {to_run} to run{extra}")

    def item_begin(self, stage: str, item_id: str, reason: str) -> None:
        """An item starts running."""
        with self._lock:
            st = self.stats[stage]
            st.running[item_id] = {"t0": time.monotonic()}
            if not self.tty:
                self._write(printable(f"  {item_id}: running ({reason})"))
            self._draw()

    def item_progress(self, stage: str, item_id: str, event: dict[str, Any]) -> None:
        """Progress reported from inside an item."""
        with self._lock:
            st = self.stats.get(stage)
            if st is None or item_id not in st.running:
                return
            if "warning" in event:
                self._write(printable(f"  {item_id}: warning: {event['warning']}"))
                self._draw()
                return
            st.running[item_id].update(event)
            if self.tty:
                self._draw()
            elif time.monotonic() - self._last_draw > 5:
                self._last_draw = time.monotonic()
                self._write("  " + self._item_text(item_id, st.running[item_id]))

    def item_end(self, stage: str, item_id: str, ok: bool, error: str = "", log: str = "",
                 peak_rss_mb: float = 0.0) -> None:
        """An item finished (with its peak resident memory, when known)."""
        with self._lock:
            st = self.stats[stage]
            st.peak_rss_mb = max(st.peak_rss_mb, peak_rss_mb)
            info = st.running.pop(item_id, {"t0": time.monotonic()})
            took = time.monotonic() - info["t0"]
            st.busy += took
            if ok:
                st.ran += 1
            else:
                st.failed += 1
            done = st.ran + st.failed
            todo = st.total - st.up_to_date
            elapsed = time.monotonic() - (st.start or time.monotonic())
            rate = done / elapsed if elapsed > 0 else 0.0
            eta = (todo - done) / rate if rate > 0 else 0.0
            status = self._paint("done", "32") if ok else self._paint(printable(f"FAILED: {error}"), "31") + (
                printable(f" (log: {log})") if log else "")
            self._write(f"  [{done}/{todo}] {printable(item_id)} {status} in {fmt_seconds(took)}"
                        + (f" | {rate:.2f} items/s, ETA {fmt_seconds(eta)}" if ok and todo - done > 0 else ""))
            self._draw()

    def stage_end(self, name: str) -> None:
        """A stage finished (or was skipped)."""
        with self._lock:
            st = self.stats.setdefault(name, StageStats(name))
            st.end = time.monotonic()

    def _paint(self, text: str, code: str) -> str:
        return f"\033[{code}m{text}\033[0m" if self.color else text

    def _item_text(self, item_id: str, info: dict[str, Any]) -> str:
        text = printable(item_id)
        if "done" in info:
            done, total, unit = info["done"], info.get("total"), info.get("unit", "it")
            elapsed = max(time.monotonic() - info["t0"], 1e-9)
            rate = done / elapsed
            shown = f"{done:.0f}" if float(done).is_integer() else f"{done:.1f}"
            if total:
                settled = elapsed > 2 and done > 0.01 * total  # a rate from the first instants is noise
                eta = fmt_seconds((total - done) / rate) if settled and rate > 0 else "?"
                text += f" {shown}/{total:g} {unit} ({100 * done / total:.0f}%) {rate:.2f} {unit}/s ETA {eta}"
            else:
                text += f" {shown} {unit} {rate:.1f} {unit}/s"
        return text

    def _draw(self) -> None:
        if not self.tty or self.quiet:
            return
        running = [(iid, info) for st in self.stats.values() for iid, info in st.running.items()]
        if not running:
            return
        line = " | ".join(self._item_text(iid, info) for iid, info in running[:3])
        if len(running) > 3:
            line += f" | +{len(running) - 3} more"
        width = 150
        line = line[:width]
        self.stream.write("\r" + line + " " * max(0, self._line_len - len(line)))
        self.stream.flush()
        self._line_len = len(line)

    def table(self, order: list[str], wall: float) -> str:
        """The timing table printed at the end of a run."""
        retries = any(st.retried for st in self.stats.values())
        rows = [("stage", "items", "ran", "up-to-date", "failed", "removed", *(("retried",) if retries else ()), "time",
                 "peak RSS")]
        for name in order:
            st = self.stats.get(name)
            if st is None:
                continue
            took = (st.end or time.monotonic()) - (st.start or time.monotonic())
            rows.append((printable(name), str(st.total), str(st.ran), str(st.up_to_date), str(st.failed), str(st.removed),
                         *((str(st.retried),) if retries else ()), fmt_seconds(took) if st.ran or st.failed else "-",
                         f"{st.peak_rss_mb:.0f} MiB" if st.peak_rss_mb else "-"))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
        lines.append(f"total {fmt_seconds(wall)}")
        return "\n".join(lines)
