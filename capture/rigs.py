"""Rigs: an ordered list of animation channels, each with a face region, plus the channels that open the mouth.

Built-in rigs are data files beside this module: `faceshift51` (Faceshift's 51, the default, with their
ARKit names as aliases) and `arkit52` (ARKit's 52 in the Live Link Face app's column order, with their
Faceshift names as aliases). Any other rig is declared from a list of names (a channel file, a names
`.npy`, or an export's header) and travels with its takes as `rig.json`.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from dag import durable
from dag.errors import InputError, show
from dag.escape import unprintable

DATA = Path(__file__).parent / "data"
BUILTIN = ("faceshift51", "arkit52")
REGIONS = ("upper", "lower")
_UPPER = re.compile(r"eye|brow|lid|blink|squint|gaze|look", re.I)
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class RigError(InputError):
    """A rig that cannot be used, or channels that disagree with one; the message names file or field."""


@dataclass(frozen=True)
class Rig:
    """An ordered channel list with a region per channel, the mouth-opening channels and the export scale."""

    name: str
    channels: tuple[str, ...]
    regions: tuple[str, ...]
    mouth: tuple[str, ...] = ()
    scale: float = 1.0  # full scale of the values as exported: 100 (Faceshift) or 1 (ARKit, most DCC rigs)
    aliases: tuple[tuple[str, ...], ...] = field(default=())  # other names per channel (matched case-insensitively)

    @property
    def width(self) -> int:
        """Number of channels."""
        return len(self.channels)

    def index(self, name: str) -> int:
        """Position of a channel by exact name."""
        return self.channels.index(name)

    def lookup(self) -> dict[str, int]:
        """Lower-cased channel names and aliases to positions."""
        table: dict[str, int] = {}
        for i, name in enumerate(self.channels):
            table.setdefault(name.lower(), i)
            for alias in (self.aliases[i] if self.aliases else ()):
                table.setdefault(alias.lower(), i)
        return table

    def recorded(self, face_region: str) -> list[bool]:
        """Which channels a take of this face region records ('full': all; 'lower' or 'upper': that region)."""
        if face_region == "full":
            return [True] * self.width
        if face_region in REGIONS:
            return [r == face_region for r in self.regions]
        raise RigError(f"face region must be 'full', 'lower' or 'upper', not {face_region!r}")

    def mouth_indices(self) -> list[int]:
        """Positions of the mouth-opening channels."""
        return [self.index(m) for m in self.mouth]

    def to_dict(self) -> dict[str, Any]:
        """The rig as a JSON-able record (rig.json, manifests, checkpoints)."""
        doc: dict[str, Any] = {"name": self.name, "channels": list(self.channels), "regions": list(self.regions),
                               "mouth": list(self.mouth), "scale": self.scale}
        if self.aliases:
            doc["aliases"] = [list(a) for a in self.aliases]
        return doc

    @classmethod
    def from_dict(cls, doc: Any, where: str) -> "Rig":
        """A rig from its record; RigError names `where` and the field at fault."""
        if not isinstance(doc, dict):
            raise RigError(f"{where}: expected a mapping with 'channels'")
        name = str(doc.get("name", ""))
        names = doc.get("channels")
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise RigError(f"{where}: field channels: expected a list of names")
        return make(name, names, regions=doc.get("regions"), mouth=doc.get("mouth"), scale=doc.get("scale", 1.0),
                    aliases=doc.get("aliases"), where=where)


def make(name: str, names: list[str], regions: Any = None, mouth: Any = None, scale: Any = 1.0,
         aliases: Any = None, where: str = "rig") -> Rig:
    """A checked rig: unique non-empty names; regions a list, a {name: region} mapping or guessed from names."""
    if not _NAME.match(name or ""):
        raise RigError(f"{where}: rig name {name!r}: use letters, digits, '_', '-' and '.'")
    clean = [str(n).strip() for n in names]
    if not clean:
        raise RigError(f"{where}: rig {name} has no channels")
    seen: dict[str, int] = {}
    for i, n in enumerate(clean):
        if not n:
            raise RigError(f"{where}: channel {i + 1} has an empty name")
        if unprintable(n):  # a newline or U+2028 splits a CSV header's line, U+202E reverses what follows
            raise RigError(f"{where}: channel {i + 1} {show(n)}: control, format and bidi characters are not allowed in a name")
        if n.lower() in seen:
            raise RigError(f"{where}: channel {i + 1} '{n}' repeats channel {seen[n.lower()] + 1}")
        seen[n.lower()] = i
    if regions is None:
        regs = ["upper" if _UPPER.search(n) else "lower" for n in clean]
    elif isinstance(regions, dict):
        regs = ["upper" if _UPPER.search(n) else "lower" for n in clean]
        for key, reg in regions.items():
            if str(key).lower() not in seen:
                raise RigError(f"{where}: field regions: '{key}' is not a channel of rig {name}")
            regs[seen[str(key).lower()]] = reg
    else:
        regs = list(regions)
        if len(regs) != len(clean):
            raise RigError(f"{where}: field regions: {len(regs)} regions for {len(clean)} channels")
    bad = [r for r in regs if r not in REGIONS]
    if bad:
        raise RigError(f"{where}: field regions: {bad[0]!r} is not 'upper' or 'lower'")
    mouth_names = []
    for m in list(mouth or []):
        if str(m).lower() not in seen:
            raise RigError(f"{where}: field mouth: '{m}' is not a channel of rig {name}")
        mouth_names.append(clean[seen[str(m).lower()]])
    try:
        full = float(scale)
    except (TypeError, ValueError):
        raise RigError(f"{where}: field scale: {scale!r} is not a number") from None
    if full not in (1.0, 100.0):
        raise RigError(f"{where}: field scale: {full:g} (values run 0-1 or 0-100)")
    al = tuple(tuple(str(x) for x in a) for a in aliases) if aliases else ()
    if al and len(al) != len(clean):
        raise RigError(f"{where}: field aliases: {len(al)} entries for {len(clean)} channels")
    return Rig(name, tuple(clean), tuple(regs), tuple(mouth_names), full, al)


@lru_cache(maxsize=None)
def builtin(name: str) -> Rig:
    """A built-in rig by name; RigError for others."""
    if name == "faceshift51":
        with open(DATA / "blendshapes51.csv", newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        return make(name, [r["faceshift"] for r in rows], regions=[r["region"] for r in rows],
                    mouth=["JawOpen", "LipsLowerDown_L", "LipsLowerDown_R", "LipsFunnel"], scale=100.0,
                    aliases=[[r["arkit"]] for r in rows], where=str(DATA / "blendshapes51.csv"))
    if name == "arkit52":
        with open(DATA / "arkit52.csv", newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        return make(name, [r["name"] for r in rows], regions=[r["region"] for r in rows],
                    mouth=["JawOpen", "MouthLowerDownLeft", "MouthLowerDownRight", "MouthFunnel"], scale=1.0,
                    aliases=[[r["faceshift"]] if r["faceshift"] else [] for r in rows], where=str(DATA / "arkit52.csv"))
    raise RigError(f"rig '{name}' is not built in ({', '.join(BUILTIN)}); declare it with --channel-names or in params.yaml catalog.rigs")


MAX_NAMES_BYTES = 1 << 20  # a channel names file (thousands of names fit in a few kB)


def read_names(path: Path) -> list[str]:
    """Channel names from a names `.npy`, a JSON list, a text file (one per line) or a CSV header."""
    import numpy as np

    if not path.is_file():
        raise RigError(f"{path}: no such channel file")
    suffix = path.suffix.lower()
    if suffix in (".csv", ".tsv"):  # the header of a CSV (an export, perhaps): only its first line is read
        return _header_names(path, "\t" if suffix == ".tsv" else ",")
    if path.stat().st_size > MAX_NAMES_BYTES:  # refused from its size, before it is read
        raise RigError(f"{path}: larger than {MAX_NAMES_BYTES >> 20} MiB: not a list of channel names")
    if suffix == ".npy":
        try:
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # numpy warns about headers written by Python 2
                arr = np.load(path, allow_pickle=False)
        except ValueError as exc:
            raise RigError(f"{path}: not a plain names array ({str(exc).splitlines()[0][:80]}; pickled arrays are refused)") from None
        except Exception as exc:  # noqa: BLE001 - numpy raises many kinds for damaged files
            raise RigError(f"{path}: not a readable .npy file ({type(exc).__name__})") from None
        if arr.dtype.kind not in "US" or arr.ndim != 1:
            raise RigError(f"{path}: expected a 1-D array of names, got {arr.dtype} {arr.shape}")
        return [str(x.decode() if isinstance(x, bytes) else x) for x in arr.tolist()]
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise RigError(f"{path}: not UTF-8 text") from None
    if suffix == ".json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise RigError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(doc, list) or not all(isinstance(n, str) for n in doc):
            raise RigError(f"{path}: expected a JSON list of names")
        return doc
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise RigError(f"{path}: no channel names")
    if len(lines) == 1:
        return next(csv.reader([lines[0]]))
    return [ln.strip() for ln in lines]


def _header_names(path: Path, delimiter: str) -> list[str]:
    """The names in a CSV's first non-empty line, read line by line up to MAX_NAMES_BYTES."""
    with open(path, encoding="utf-8-sig", newline="") as fh:
        try:
            while line := fh.readline(MAX_NAMES_BYTES + 1):
                if len(line) > MAX_NAMES_BYTES:
                    raise RigError(f"{path}: its header line is longer than {MAX_NAMES_BYTES >> 20} MiB")
                if line.strip():
                    return next(csv.reader([line.rstrip("\r\n")], delimiter=delimiter))
        except UnicodeDecodeError:
            raise RigError(f"{path}: not UTF-8 text") from None
    raise RigError(f"{path}: no channel names")


def mapping(src: Rig, dst: Rig) -> list[tuple[int, int]]:
    """(source index, destination index) of channels that two rigs share by name or alias."""
    table = dst.lookup()
    pairs = []
    for i, name in enumerate(src.channels):
        for key in (name, *(src.aliases[i] if src.aliases else ())):
            j = table.get(key.lower())
            if j is not None:
                pairs.append((i, j))
                break
    return pairs


RIG_FILE = "rig.json"


def for_take(folder: Path, rig_name: str) -> Rig:
    """The rig of a take folder: its rig.json when it has one, else the built-in rig of that name."""
    path = folder / RIG_FILE
    if path.is_file():
        from .records import read_json

        rig = Rig.from_dict(read_json(path, RigError), str(path))
        if rig.name != rig_name:
            raise RigError(f"{path}: field name: rig '{rig.name}', but session.json names '{rig_name}'")
        return rig
    return builtin(rig_name)


def write_rig(folder: Path, rig: Rig) -> None:
    """rig.json of a take folder (custom rigs only; built-in rigs are known by name)."""
    durable.write_text(folder / RIG_FILE, json.dumps(rig.to_dict(), indent=1) + "\n")
