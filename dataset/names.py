"""Solver column names to canonical channels: Faceshift and ARKit names, case-insensitive, never by position."""

from __future__ import annotations

import difflib
from dataclasses import dataclass

from capture import channels as C

FACESHIFT_META = {"timestamp", "frame", "tracking", *C.HEAD_POSE}
LIVELINK_META = {"timecode", "blendshapecount", "headyaw", "headpitch", "headroll", "lefteyeyaw", "lefteyepitch",
                 "lefteyeroll", "righteyeyaw", "righteyepitch", "righteyeroll"}
TONGUE = "tongueout"


class ImportError_(ValueError):
    """A rejected export; the message names file, line and column."""

    user_facing = True


@dataclass(frozen=True)
class ColumnMap:
    """Where each canonical channel sits in the file, and which columns are kept aside."""

    channel_cols: dict[int, str]  # canonical index -> column name as written
    tongue_col: str | None


def _lookup() -> dict[str, tuple[int, str]]:
    table: dict[str, tuple[int, str]] = {}
    for ch in C.channels():
        table[ch.faceshift.lower()] = (ch.index, "faceshift")
        table[ch.arkit.lower()] = (ch.index, "arkit")
    return table


def map_columns(path: str, header: list[str], meta: set[str]) -> ColumnMap:
    """Map a header's blendshape columns; an unknown name is an error that suggests the closest known one."""
    table = _lookup()
    known = list(table) + sorted(meta) + [TONGUE]
    seen: dict[int, str] = {}
    tongue = None
    for pos, name in enumerate(header, 1):
        key = name.strip().lower()
        if not key:
            continue
        if key in meta:
            continue
        if key == TONGUE:
            tongue = name
            continue
        if key not in table:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f" (did you mean '{_display(close[0])}'?)" if close else ""
            raise ImportError_(f"{path}: line 1, column {pos}: unknown blendshape name '{name}'{hint}")
        index, _ = table[key]
        if index in seen:
            raise ImportError_(f"{path}: line 1, column {pos}: '{name}' names the same channel as '{seen[index]}'")
        seen[index] = name
    if not seen:
        raise ImportError_(f"{path}: line 1: no blendshape columns found")
    return ColumnMap(seen, tongue)


def _display(key: str) -> str:
    for ch in C.channels():
        if ch.faceshift.lower() == key:
            return ch.faceshift
        if ch.arkit.lower() == key:
            return ch.arkit[0].upper() + ch.arkit[1:]
    return key
