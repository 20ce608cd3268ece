"""Solver column names to a rig's channels: names and aliases, case-insensitive, never by position."""

from __future__ import annotations

import difflib
from dataclasses import dataclass

from capture import channels as C
from capture.rigs import Rig
from dag.errors import InputError

FACESHIFT_META = {"timestamp", "frame", "tracking", *C.HEAD_POSE}
LIVELINK_META = {"timecode", "blendshapecount", "headyaw", "headpitch", "headroll", "lefteyeyaw", "lefteyepitch",
                 "lefteyeroll", "righteyeyaw", "righteyepitch", "righteyeroll"}
TONGUE = "tongueout"  # kept aside when the rig has no such channel (Faceshift's 51)


class ImportError_(InputError):
    """A rejected export; the message names file, line and column."""


@dataclass(frozen=True)
class ColumnMap:
    """Where each rig channel sits in the file, and which columns are kept aside."""

    channel_cols: dict[int, str]  # rig index -> column name as written
    tongue_col: str | None


def map_columns(path: str, header: list[str], meta: set[str], rig: Rig) -> ColumnMap:
    """Map a header's channel columns; an unknown name is an error that suggests the closest known one."""
    table = rig.lookup()
    known = list(table) + sorted(meta) + [TONGUE]
    seen: dict[int, str] = {}
    tongue = None
    for pos, name in enumerate(header, 1):
        key = name.strip().lower()
        if not key or key in meta:
            continue
        if key not in table and key == TONGUE:
            tongue = name
            continue
        if key not in table:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f" (did you mean '{_display(close[0], rig)}'?)" if close else ""
            raise ImportError_(f"{path}: line 1, column {pos}: unknown channel name '{name}' for rig {rig.name}{hint}")
        index = table[key]
        if index in seen:
            raise ImportError_(f"{path}: line 1, column {pos}: '{name}' names the same channel as '{seen[index]}'")
        seen[index] = name
    if not seen:
        raise ImportError_(f"{path}: line 1: no channel of rig {rig.name} found")
    return ColumnMap(seen, tongue)


def _display(key: str, rig: Rig) -> str:
    for i, name in enumerate(rig.channels):
        for cand in (name, *(rig.aliases[i] if rig.aliases else ())):
            if cand.lower() == key:
                return cand[0].upper() + cand[1:] if cand != name else cand
    return key
