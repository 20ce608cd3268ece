"""Start/end events that toy stages append to events.jsonl, and how many items ran at once."""

from __future__ import annotations

import json
from pathlib import Path


def read_events(ws: Path) -> list[dict]:
    """The events written so far."""
    return [json.loads(line) for line in (ws / "events.jsonl").read_text().splitlines()]


def most_at_once(events: list[dict]) -> int:
    """The largest number of items between their start and end events at one moment."""
    marks = sorted([(e["start"], 1) for e in events if "start" in e] + [(e["end"], -1) for e in events if "end" in e])
    now = most = 0
    for _, d in marks:
        now += d
        most = max(most, now)
    return most
