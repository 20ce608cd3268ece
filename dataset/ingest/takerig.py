"""The one rig check of a take's export, shared by `a2f add-take` and `a2f attach-solver`: the rig named (or the
subset's) against the channel file, the subset's declared rig and actor, and the channels its face region records."""

from __future__ import annotations

from pathlib import Path

from capture.rigs import BUILTIN, Rig, RigError, builtin, make, read_names

from dataset import catalog as K
def resolve(cat: K.Catalog, name: str | None, channel_names: Path | None, mouth: tuple[str, ...] = (),
            extra: dict[str, Rig] | None = None) -> Rig | None:
    """The rig called `name` (declared, registered, built in or in `extra`), its channels checked against
    `channel_names`; a new rig of those channels when the name is unknown; None when no name is given."""
    known = {**(extra or {}), **cat.rigs}
    if channel_names is not None:
        names = read_names(channel_names)
        where = f"--channel-names {channel_names}"
        if name is None:
            raise RigError(f"{where}: name the rig these channels belong to (--rig NAME)")
        if name in BUILTIN or name in known:
            rig = known.get(name) or builtin(name)
            same_channels(rig, names, where)
            return rig
        return make(name, names, mouth=list(mouth) or None, where=where)
    if name is None:
        return None
    return known.get(name) or cat.rig(name)


def same_channels(rig: Rig, names: list[str], where: str) -> None:
    """RigError naming the first channel missing from, or extra to, the rig (names as capture.rigs.make keeps them:
    stripped, case-insensitive)."""
    table = rig.lookup()
    clean = [str(n).strip() for n in names]
    extra = next((n for n in clean if n.lower() not in table), None)
    if extra is not None:
        raise RigError(f"{where}: extra channel '{extra}': not a channel of rig {rig.name}")
    mapped = {table[n.lower()] for n in clean}
    missing = next((c for i, c in enumerate(rig.channels) if i not in mapped), None)
    if missing is not None:
        raise RigError(f"{where}: missing channel '{missing}' of rig {rig.name}")


def check_subset(cat: K.Catalog, subset: str, rig: Rig, actor: str | None = None) -> K.SubsetDecl | None:
    """The subset's declaration (None when undeclared); RigError when it is on another rig or another actor's."""
    declared = cat.subsets.get(subset)
    if declared is not None and declared.rig != rig.name:
        raise RigError(f"subset {subset} is on rig {declared.rig}, not {rig.name}")
    if declared is not None and actor and actor != declared.actor:
        raise RigError(f"--actor {actor}: subset {subset} is actor {declared.actor}'s")
    return declared


def check_channels(export: Path, subset: str, rig: Rig, region: str, present: list[str]) -> None:
    """RigError naming the first channel of the subset's rig and region that the export lacks."""
    have = set(present)
    missing = next((c for c, rec in zip(rig.channels, rig.recorded(region)) if rec and c not in have), None)
    if missing is not None:
        raise RigError(f"{export}: missing channel '{missing}' (subset {subset}: rig {rig.name}, face region {region})")


def needs_register(cat: K.Catalog, subset: str, rig: Rig) -> bool:
    """Whether the catalog lacks the subset or the rig (add both to catalog.yaml)."""
    return subset not in cat.subsets or (rig.name not in BUILTIN and rig.name not in cat.rigs)
