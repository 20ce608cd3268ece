"""The 51 canonical Faceshift blendshape channels, their ARKit names and face regions."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

SPEC = Path(__file__).parent / "data" / "blendshapes51.csv"
HEAD_POSE = ("head_rx", "head_ry", "head_rz", "head_tx", "head_ty", "head_tz")


@dataclass(frozen=True)
class Channel:
    """One blendshape channel."""

    index: int
    faceshift: str
    arkit: str
    region: str  # "upper" (eyes, brows) or "lower" (jaw, lips, cheeks, nose)


@lru_cache(maxsize=1)
def channels() -> tuple[Channel, ...]:
    """All 51 channels in canonical order."""
    with open(SPEC, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    out = tuple(Channel(int(r["index"]), r["faceshift"], r["arkit"], r["region"]) for r in rows)
    assert [c.index for c in out] == list(range(51)), f"{SPEC}: indices must run 0..50"
    return out


def names() -> list[str]:
    """Faceshift names in canonical order."""
    return [c.faceshift for c in channels()]


def index_of(name: str) -> int:
    """Canonical index of a Faceshift name (exact)."""
    return {c.faceshift: c.index for c in channels()}[name]


def region_names(region: str) -> list[str]:
    """Faceshift names of one region, 'lower' or 'upper', in canonical order."""
    return [c.faceshift for c in channels() if c.region == region]


def recorded_names(face_region: str) -> list[str]:
    """Channels a take records: 'lower' (F sets) or 'full' (M sets)."""
    if face_region == "full":
        return names()
    if face_region == "lower":
        return region_names("lower")
    raise ValueError(f"face region must be 'lower' or 'full', not {face_region!r}")
