"""The workspace's catalog: rigs, and each subset's actor, rig and face region.

Declared in params.yaml under `catalog:` (the paper's F1-F4 / M1-M2 layout by default), and extended
by `a2f add-take`, which registers a new subset (and a rig declared from a channel file) in the
workspace's `catalog.yaml`. Both have the same shape:

    catalog:
      rigs:
        myrig: {channels: rigs/myrig.txt, mouth: [jaw_open], regions: {brow_l: upper}, scale: 1}
      subsets:
        F1: {actor: F, rig: faceshift51, face_region: lower}
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from dag import durable, yamlio
from dag.errors import InputError

from capture.rigs import BUILTIN, Rig, RigError, builtin, make, read_names

REGISTRY = "catalog.yaml"
REGIONS = ("full", "lower", "upper")


@dataclass(frozen=True)
class SubsetDecl:
    """What a subset is: whose face, on which rig, which region of it."""

    actor: str
    rig: str
    face_region: str


@dataclass
class Catalog:
    """Rigs and subsets known to a workspace."""

    root: Path
    rigs: dict[str, Rig] = field(default_factory=dict)
    subsets: dict[str, SubsetDecl] = field(default_factory=dict)
    registered: dict[str, Any] = field(default_factory=dict)  # the catalog.yaml document

    def rig(self, name: str) -> Rig:
        """A rig by name: declared or registered, else built in."""
        return self.rigs[name] if name in self.rigs else builtin(name)


def _rig_decl(root: Path, name: str, body: Any, where: str) -> Rig:
    if not isinstance(body, dict):
        raise RigError(f"{where}: rigs.{name}: expected a mapping with 'channels'")
    chans = body.get("channels")
    if isinstance(chans, str):
        path = (root / chans).resolve()
        if not path.is_relative_to(root.resolve()):
            raise RigError(f"{where}: rigs.{name}.channels: '{chans}' is outside the workspace")
        chans = read_names(path)
    if not isinstance(chans, list):
        raise RigError(f"{where}: rigs.{name}.channels: expected a file or a list of names")
    return make(name, chans, regions=body.get("regions"), mouth=body.get("mouth"), scale=body.get("scale", 1.0),
                where=f"{where}: rigs.{name}")


def _merge(cat: Catalog, doc: Any, where: str) -> None:
    if doc is None:
        return
    if not isinstance(doc, dict):
        raise RigError(f"{where}: catalog: expected a mapping of rigs and subsets")
    for name, body in (doc.get("rigs") or {}).items():
        if name in BUILTIN:
            raise RigError(f"{where}: rigs.{name}: a built-in rig cannot be redeclared")
        rig = _rig_decl(cat.root, str(name), body, where)
        if name in cat.rigs and cat.rigs[name] != rig:
            raise RigError(f"{where}: rigs.{name}: declared differently in params.yaml and {REGISTRY}")
        cat.rigs[str(name)] = rig
    for name, body in (doc.get("subsets") or {}).items():
        if not isinstance(body, dict) or not all(k in body for k in ("actor", "rig")):
            raise RigError(f"{where}: subsets.{name}: expected {{actor: A, rig: R, face_region: full|lower|upper}}")
        decl = SubsetDecl(str(body["actor"]), str(body["rig"]), str(body.get("face_region", "full")))
        if decl.face_region not in REGIONS:
            raise RigError(f"{where}: subsets.{name}.face_region: {decl.face_region!r} is not one of {', '.join(REGIONS)}")
        if name in cat.subsets and cat.subsets[name] != decl:
            raise RigError(f"{where}: subsets.{name}: declared differently in params.yaml and {REGISTRY}")
        cat.subsets[str(name)] = decl


def read_mapping(path: Path) -> dict:
    """A YAML file's top-level mapping ({} when absent); RigError naming the file when it is not one."""
    if not path.is_file():
        return {}
    try:
        doc = yamlio.load_file(path, str(path)) or {}
    except InputError as exc:
        raise RigError(str(exc)) from None
    if not isinstance(doc, dict):
        raise RigError(f"{path}: expected a mapping at the top level")
    return doc


def load(root: Path, params: dict | None = None) -> Catalog:
    """The catalog of a workspace: params.yaml `catalog:` (read here unless given) and catalog.yaml."""
    if params is None:
        params = read_mapping(root / "params.yaml")
    cat = Catalog(root)
    _merge(cat, params.get("catalog"), "params.yaml: catalog")
    reg = root / REGISTRY
    cat.registered = read_mapping(reg)
    _merge(cat, cat.registered, str(reg))
    for name, decl in cat.subsets.items():
        cat.rig(decl.rig)  # a subset must name a known rig
    return cat


def register(cat: Catalog, subset: str, decl: SubsetDecl, rig: Rig) -> Callable[[], None]:
    """Add a subset (and its rig, when not built in or declared) to the workspace's catalog.yaml, atomically; returns
    the undo that puts the catalog.yaml before it back. Call both under the workspace's records lock."""
    path = cat.root / REGISTRY
    before = path.read_bytes() if path.is_file() else None
    doc = json.loads(json.dumps(cat.registered or {}))
    if rig.name not in BUILTIN and rig.name not in cat.rigs:
        body = {"channels": list(rig.channels), "regions": list(rig.regions), "mouth": list(rig.mouth), "scale": rig.scale}
        doc.setdefault("rigs", {})[rig.name] = body
    if subset not in cat.subsets:
        doc.setdefault("subsets", {})[subset] = {"actor": decl.actor, "rig": decl.rig, "face_region": decl.face_region}
    if doc == cat.registered:
        return lambda: None
    durable.write_text(path, "# subsets and rigs registered by `a2f add-take`\n" + yaml.safe_dump(doc, sort_keys=True))

    def undo() -> None:
        if before is None:
            path.unlink(missing_ok=True)
        else:
            durable.write_bytes(path, before)

    return undo
