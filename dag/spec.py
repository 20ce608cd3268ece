"""pipelines.yaml: parsing, validation and expansion of stages into items (one unit of work each)."""

from __future__ import annotations

import glob as globlib
import hashlib
import json
import os
import posixpath
import re
import shlex
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import names
from . import params as P
from . import resources as R
from .resources import Resources
from .errors import SpecError
from .fsutil import state_dir

PIPELINE_FILE = "pipelines.yaml"
PARAMS_FILE = "params.yaml"
STAGE_KEYS = {"call", "cmd", "deps", "outs", "params", "foreach", "desc", "resources"}
TOP_KEYS = {"stages", "params"}
_VAR = re.compile(r"\$\{([^}]*)\}")
_ITEM_VARS = {"item", "item.name", "item.parent"}
_CALL = re.compile(r"^[A-Za-z_][\w]*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")


@dataclass(frozen=True)
class Foreach:
    """How a stage fans out: a static list, a glob over the workspace, or a list-valued param."""

    kind: str  # "list" | "glob" | "param" | "call" (a function of params and workspace, asked when the stage starts)
    #          | "resolved" (dvc.yaml: items given whole)
    values: tuple[str, ...] = ()
    pattern: str = ""


@dataclass(frozen=True)
class StageDef:
    """One stage as declared, with `${item}` still unexpanded."""

    name: str
    call: str | None
    cmd: str | None
    deps: tuple[str, ...]
    outs: tuple[str, ...]
    params: tuple[str, ...]
    foreach: Foreach | None
    desc: str = ""
    resources: Resources = Resources()
    items: tuple["Item", ...] = ()  # dvc.yaml: each instance as DVC resolves it (foreach kind "resolved" for foreach/matrix)
    always_changed: bool = False  # dvc.yaml: every run reruns it
    frozen: bool = False  # dvc.yaml: never run


@dataclass(frozen=True)
class Item:
    """One concrete unit of work: a stage, or one foreach value of it."""

    stage: str
    key: str | None
    call: str | None
    cmd: str | None
    deps: tuple[str, ...]
    outs: tuple[str, ...]
    params: tuple[str, ...]
    resources: Resources = Resources()  # not in definition_hash: where an item runs never changes what it computes
    persist: tuple[str, ...] = ()  # outs left in place while the cmd runs (dvc.yaml `persist: true`)

    @property
    def id(self) -> str:
        """`stage` or `stage@item`, as shown to users and accepted as a target."""
        return self.stage if self.key is None else f"{self.stage}@{self.key}"

    @property
    def log_name(self) -> str:
        """File name under logs/ for this item (one file there, whatever the stage name and key hold)."""
        return names.log_file(self.stage, self.key)

    def definition_hash(self) -> str:
        """Hash of everything the user declared for this item."""
        blob = json.dumps(
            {"call": self.call, "cmd": self.cmd, "deps": self.deps, "outs": self.outs, "params": self.params},
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Pipeline:
    """A parsed workspace: its stages in file order and its resolved params."""

    root: Path
    stages: dict[str, StageDef]
    params: dict[str, Any]
    overrides: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # what the pipeline file declares that a2f keeps and ignores
    source: str = PIPELINE_FILE

    def error(self, stage: str | None, key: str | None, msg: str) -> SpecError:
        """An error naming the file that declares `stage` (pipelines.yaml, or the stage's dvc.yaml), stage and key."""
        if self.source == PIPELINE_FILE:
            return _err(stage, key, msg)
        from .dvcfile import stage_error

        return stage_error(stage, key, msg)


def _err(stage: str | None, key: str | None, msg: str) -> SpecError:
    where = PIPELINE_FILE
    if stage is not None:
        where += f": stage '{stage}'"
    if key is not None:
        where += f": key '{key}'"
    return SpecError(f"{where}: {msg}")


def norm_path(stage: str, key: str, raw: Any, err=_err) -> str:
    """Normalise a declared path (keeping a trailing '/'), rejecting ones that leave the workspace; `err` makes the
    error (stage, key, message), naming the file that declares it."""
    if not isinstance(raw, str) or not raw.strip():
        raise err(stage, key, f"expected a path string, got {raw!r}")
    text = raw.strip()
    trailing = text.endswith("/")
    if text.startswith("/") or re.match(r"^[A-Za-z]:[\\/]", text):
        raise err(stage, key, f"path '{text}' is absolute: paths are relative to the workspace")
    normed = posixpath.normpath(text)
    if normed == ".." or normed.startswith("../"):
        raise err(stage, key, f"path '{text}' is outside the workspace")
    if normed == ".":
        raise err(stage, key, f"path '{text}' is the whole workspace")
    return normed + ("/" if trailing else "")


STATE = (".a2f", ".git", ".dvc", "logs", "pipelines.lock", PIPELINE_FILE, PARAMS_FILE, "catalog.yaml", "dvc.yaml",
         "dvc.lock")  # a2f's state and records, the specifications: never an out, nor inside or around one


def out_path(stage: str, key: str, raw: Any, reserved: tuple[str, ...] = STATE, err=_err) -> str:
    """`norm_path` of an out, refused where it is, holds or lies inside a2f's state, a record or a specification
    (`reserved`: workspace-relative paths); a templated out is checked once its items are known."""
    path = norm_path(stage, key, raw, err)
    bare = path.rstrip("/")
    for kept in reserved if "${" not in path else ():
        if bare == kept or bare.startswith(kept + "/") or kept.startswith(bare + "/"):
            raise err(stage, key, f"'{path}' would overwrite '{kept}' (a2f's state, a record or a specification): "
                                  "outputs go elsewhere")
    return path


def lock_out_ok(stage: "StageDef", path: str, reserved: tuple[str, ...] = STATE) -> bool:
    """Whether an out path read from the lock (a record that may come from elsewhere) is one of `stage`'s declared
    outs or an instance of one of its templates, and clear of a2f's state: the only paths pruning and recovery touch."""
    bare = path.rstrip("/")
    if any(bare == k or bare.startswith(k + "/") or k.startswith(bare + "/") for k in reserved):
        return False
    for template in stage.outs:
        pattern = ".+".join(re.escape(part) for part in re.split(r"\$\{[^}]*\}", template.rstrip("/")))
        if re.fullmatch(pattern, bare):
            return True
    return False


def item_key(stage: str, key: str, err=_err) -> str:
    """`key`, checked as an item key (see dag.names)."""
    problem = names.key_problem(key)
    if problem:
        raise err(stage, "foreach", problem)
    return key


def _string_list(stage: str, key: str, value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    if not isinstance(value, list) or not all(isinstance(v, (str, int, float)) for v in value):
        raise _err(stage, key, "expected a list of strings")
    return [str(v) for v in value]


def _check_vars(stage: str, key: str, text: str, has_foreach: bool, params: dict[str, Any], allow_params: bool) -> None:
    for var in _VAR.findall(text):
        if var in _ITEM_VARS:
            if not has_foreach:
                raise _err(stage, key, f"'${{{var}}}' used but the stage has no foreach")
        elif allow_params and P.has(params, var):
            continue
        elif allow_params:
            raise _err(stage, key, f"'${{{var}}}' is neither an item variable nor a param{P.closest(var, params)}")
        else:
            raise _err(stage, key, f"'${{{var}}}': only ${{item}}, ${{item.name}}, ${{item.parent}} are allowed here")


def _parse_foreach(stage: str, raw: Any, params: dict[str, Any]) -> Foreach:
    if isinstance(raw, list):
        if not raw or not all(isinstance(v, (str, int)) for v in raw):
            raise _err(stage, "foreach", "expected a non-empty list of strings")
        values = tuple(str(v) for v in raw)
        if len(set(values)) != len(values):
            raise _err(stage, "foreach", "duplicate values")
        return Foreach("list", values=values)
    if isinstance(raw, dict) and len(raw) == 1:
        (kind, arg), = raw.items()
        if kind == "glob" and isinstance(arg, str):
            pattern = norm_path(stage, "foreach.glob", arg)
            return Foreach("glob", pattern=pattern)
        if kind == "param" and isinstance(arg, str):
            if not P.has(params, arg):
                raise _err(stage, "foreach.param", f"unknown param '{arg}'{P.closest(arg, params)}")
            value = P.get(params, arg)
            if not isinstance(value, list) or not all(isinstance(v, (str, int)) for v in value):
                raise _err(stage, "foreach.param", f"param '{arg}' must be a list of strings")
            return Foreach("param", values=tuple(str(v) for v in value), pattern=arg)
        if kind == "call" and isinstance(arg, str):
            if not _CALL.match(arg):
                raise _err(stage, "foreach.call", f"expected 'package.module:function', got {arg!r}")
            return Foreach("call", pattern=arg)
    raise _err(stage, "foreach", "expected a list, {glob: PATTERN}, {param: KEY} or {call: module:function}")


def parse_stage(name: str, body: Any, params: dict[str, Any]) -> StageDef:
    """Validate one stage mapping from pipelines.yaml."""
    if not re.match(r"^[A-Za-z_][\w-]*$", str(name)):
        raise _err(str(name), None, "stage names are letters, digits, '_' and '-'")
    if not isinstance(body, dict):
        raise _err(name, None, "expected a mapping of call/cmd, deps, outs, params, foreach")
    unknown = sorted(set(body) - STAGE_KEYS)
    if unknown:
        raise _err(name, unknown[0], f"unknown key (allowed: {', '.join(sorted(STAGE_KEYS))})")
    call, cmd = body.get("call"), body.get("cmd")
    if (call is None) == (cmd is None):
        raise _err(name, "call", "give exactly one of 'call' (module:function) or 'cmd' (argv string)")
    has_foreach = "foreach" in body
    foreach = _parse_foreach(name, body["foreach"], params) if has_foreach else None
    if call is not None:
        if not isinstance(call, str) or not _CALL.match(call):
            raise _err(name, "call", f"expected 'package.module:function', got {call!r}")
    else:
        if not isinstance(cmd, str) or not cmd.strip():
            raise _err(name, "cmd", "expected a non-empty command string")
        try:
            shlex.split(cmd)
        except ValueError as exc:
            raise _err(name, "cmd", f"cannot split into arguments: {exc}") from None
        _check_vars(name, "cmd", cmd, has_foreach, params, allow_params=True)
    deps = [norm_path(name, "deps", d) for d in _string_list(name, "deps", body.get("deps"))]
    outs = [out_path(name, "outs", o) for o in _string_list(name, "outs", body.get("outs"))]
    keys = _string_list(name, "params", body.get("params"))
    for key, values in (("deps", deps), ("outs", outs), ("params", keys)):
        for value in values:
            _check_vars(name, key, value, has_foreach, params, allow_params=False)
    for key in keys:
        if "${" not in key and not P.has(params, key):
            raise _err(name, "params", f"unknown param '{key}'{P.closest(key, params)}")
    if foreach is not None:
        for out in outs:
            if "${item" not in out:
                raise _err(name, "outs", f"'{out}' has no ${{item}}: every foreach item would overwrite it")
        if foreach.kind != "glob":
            for value in foreach.values:
                for key in keys:
                    concrete = substitute(key, value)
                    if not P.has(params, concrete):
                        raise _err(name, "params", f"unknown param '{concrete}' for item '{value}'")
    if len(set(o.rstrip("/") for o in outs)) != len(outs):
        raise _err(name, "outs", "the same path is listed twice")
    desc = body.get("desc") or ""
    try:
        resources = R.parse(body.get("resources"))
    except ValueError as exc:
        raise _err(name, "resources", str(exc)) from None
    return StageDef(name, call, cmd, tuple(deps), tuple(outs), tuple(keys), foreach, str(desc), resources)


def substitute(text: str, item: str | None, params: dict[str, Any] | None = None) -> str:
    """Replace ${item}, ${item.name}, ${item.parent} (and ${param} in cmd) in `text`."""

    def repl(match: re.Match[str]) -> str:
        var = match.group(1)
        if var in _ITEM_VARS and item is not None:
            stripped = item.rstrip("/")
            if var == "item":
                return stripped
            if var == "item.name":
                return posixpath.basename(stripped)
            return posixpath.dirname(stripped)
        if params is not None:
            value = P.get(params, var)
            return value if isinstance(value, str) else json.dumps(value)
        return match.group(0)

    return _VAR.sub(repl, text)


def load(root: Path, overrides: list[str] | None = None) -> Pipeline:
    """Read and validate pipelines.yaml and params.yaml under `root`."""
    state_dir(root)  # a linked .a2f/ is refused before any command writes through it
    path = root / PIPELINE_FILE
    if not path.is_file() and ((root / "dvc.yaml").is_file() or (root / ".dvc").is_dir()):
        return _load_dvc(root, overrides)  # a DVC repository: every dvc.yaml in it
    if not path.is_file():
        raise SpecError(f"{path}: no pipelines.yaml here (use -C WORKSPACE, or 'a2f init DIR')")
    doc = P.load_yaml(path)
    if not isinstance(doc, dict):
        raise SpecError(f"{PIPELINE_FILE}: expected a mapping with a 'stages' key")
    unknown = sorted(set(doc) - TOP_KEYS)
    if unknown:
        raise SpecError(f"{PIPELINE_FILE}: unknown top-level key '{unknown[0]}' (allowed: stages, params)")
    tree: dict[str, Any] = {}
    block = doc.get("params") or {}
    if not isinstance(block, dict):
        raise SpecError(f"{PIPELINE_FILE}: key 'params': expected a mapping")
    tree.update(block)
    params_path = root / PARAMS_FILE
    if params_path.is_file():
        from_file = P.load_yaml(params_path) or {}
        if not isinstance(from_file, dict):
            raise SpecError(f"{PARAMS_FILE}: expected a mapping at the top level")
        clash = sorted(set(tree) & set(from_file))
        if clash:
            raise SpecError(f"{PARAMS_FILE}: key '{clash[0]}' is also in the params block of {PIPELINE_FILE}")
        tree.update(from_file)
    tree, applied = P.apply_overrides(tree, overrides or [])
    raw_stages = doc.get("stages")
    if not isinstance(raw_stages, dict) or not raw_stages:
        raise SpecError(f"{PIPELINE_FILE}: key 'stages': expected a mapping of stage names")
    stages = {str(name): parse_stage(str(name), body, tree) for name, body in raw_stages.items()}
    stages = {name: _located(stage, root) for name, stage in stages.items()}
    return Pipeline(root=root, stages=stages, params=tree, overrides=applied)


_NOTED: set[str] = set()


def _located(stage: StageDef, root: Path) -> StageDef:
    """The stage with its calls found: a call whose module its package has moved runs at the new path, with a note."""
    from .codever import find_module

    for key in ("call", "foreach.call"):
        call = stage.call if key == "call" else (stage.foreach.pattern if stage.foreach and stage.foreach.kind == "call"
                                                 else None)
        if call is None or find_module(call.split(":")[0], root) is not None:
            continue
        from .moved import moved_call

        new = moved_call(call, root)
        if new is None or find_module(new.split(":")[0], root) is None:
            raise _err(stage.name, key, f"module '{call.split(':')[0]}' not found (not in the workspace nor installed)")
        note = (f"note: {PIPELINE_FILE}: stage '{stage.name}': {key} '{call}' has moved to '{new}'; running that "
                "(update the file to silence this note)")
        if note not in _NOTED:  # once per process, however often the pipeline is read
            _NOTED.add(note)
            print(note, file=sys.stderr)
        if key == "call":
            stage = replace(stage, call=new)
        else:
            stage = replace(stage, foreach=replace(stage.foreach, pattern=new))
    return stage


def _load_dvc(root: Path, overrides: list[str] | None) -> Pipeline:
    """A workspace with dvc.yaml and no pipelines.yaml: DVC's stages as a2f stages, foreach/matrix as items."""
    from . import dvcfile

    if not (root / ".dvc").is_dir():
        top = next((p for p in root.resolve().parents if (p / ".dvc").is_dir()), None)
        if top is not None:
            raise SpecError(f"{root}: a folder inside the DVC repository {top}: run a2f in the repository's root "
                            "folder, where DVC bounds paths too")
    tree: dict[str, Any] = {}
    if (root / PARAMS_FILE).is_file():
        tree = P.load_yaml(root / PARAMS_FILE) or {}
        if not isinstance(tree, dict):
            raise SpecError(f"{PARAMS_FILE}: expected a mapping at the top level")
    tree, applied = P.apply_overrides(tree, overrides or [])
    dvc = dvcfile.load(root, tree)
    reserved = STATE + dvc.specs()
    stages: dict[str, StageDef] = {}
    for name, instances in dvc.stages.items():
        items = tuple(_dvc_item(root, inst, reserved, dvcfile.stage_error) for inst in instances)
        first = instances[0]
        union = lambda attr: tuple(dict.fromkeys(p for it in items for p in getattr(it, attr)))  # noqa: E731
        foreach = Foreach("resolved", values=tuple(str(it.key) for it in items)) if dvc.foreach[name] else None
        stages[name] = StageDef(name, None, first.cmd if foreach is None else None, union("deps"), union("outs"),
                                union("params"), foreach, first.desc, items=items,
                                always_changed=first.always_changed, frozen=first.frozen)
    return Pipeline(root=root, stages=stages, params=tree, overrides=applied, notes=dvc.notes, source=dvcfile.DVC_FILE)


def _dvc_item(root: Path, inst, reserved: tuple[str, ...], err) -> Item:
    """One a2f item of a DVC stage instance: its key checked, outs kept off `reserved`, deps inside the workspace
    or external (DVC's `../` or absolute deps: read and hashed only)."""
    name = inst.stage
    if inst.key is not None:
        item_key(name, inst.key, err)
    outs = tuple(out_path(name, "outs", o, reserved, err) for o in inst.outs)
    return Item(name, inst.key, None, inst.cmd, tuple(_dvc_dep(root, name, d, err) for d in inst.deps), outs,
                tuple(inst.params), persist=tuple(out_path(name, "outs", o, reserved, err) for o in inst.persist))


def _dvc_dep(root: Path, stage: str, path: str, err) -> str:
    """A dvc.yaml dep: `norm_path` inside the workspace; outside it, an external dep that must not hold the
    workspace (hashing it would read a2f's own records)."""
    if not names.external(path):
        return norm_path(stage, "deps", path, err)
    full = os.path.normpath(os.path.join(os.path.realpath(root), path))
    real_root = os.path.realpath(root)
    if real_root == full or real_root.startswith(full.rstrip("/") + "/"):
        raise err(stage, "deps", f"'{path}' holds the workspace: an external dep must lie outside it")
    return path


def glob_items(root: Path, pattern: str) -> list[str]:
    """Items of a glob foreach: matches relative to the pattern's fixed leading folders, sorted."""
    parts = pattern.rstrip("/").split("/")
    fixed: list[str] = []
    for part in parts:
        if globlib.has_magic(part):
            break
        fixed.append(part)
    base = "/".join(fixed)
    want_dir = pattern.endswith("/")
    items = []
    for match in globlib.glob(pattern.rstrip("/"), root_dir=root):
        if want_dir and not os.path.isdir(os.path.join(root, match)):
            continue
        if any(p.startswith(".") for p in Path(match).parts):
            continue  # temporary and hidden folders are never items
        rel = posixpath.relpath(match.replace("\\", "/"), base) if base else match
        items.append(rel)
    return sorted(items)


def substitute_cmd(cmd: str, item: str | None, params: dict[str, Any]) -> str:
    """A cmd with ${item} and params put into each argument after splitting, quoted so that it splits back the same."""
    return shlex.join(substitute(arg, item, params) for arg in shlex.split(cmd))


def call_items(pipeline: Pipeline, stage: StageDef) -> list[str]:
    """Items of a `{call: module:function}` foreach: function(params, workspace) -> list of item strings."""
    import importlib

    module, func = stage.foreach.pattern.split(":")
    try:
        keys = getattr(importlib.import_module(module), func)(pipeline.params, pipeline.root)
    except (ImportError, AttributeError) as exc:
        raise _err(stage.name, "foreach.call", f"cannot use {stage.foreach.pattern}: {exc}") from None
    except ValueError as exc:
        raise SpecError(str(exc)) from None
    except (TypeError, KeyError) as exc:  # params of the wrong shape for the function
        raise _err(stage.name, "foreach.call", f"{stage.foreach.pattern}: params.yaml is not in the expected shape "
                                               f"({type(exc).__name__}: {exc})") from None
    if not isinstance(keys, list) or not all(isinstance(k, str) and k for k in keys) or len(set(keys)) != len(keys):
        raise _err(stage.name, "foreach.call", f"{stage.foreach.pattern} must return a list of distinct strings")
    return keys


def expand(pipeline: Pipeline, stage: StageDef, globbed: dict[str, list[str]] | None = None) -> list[Item]:
    """The concrete items of a stage now (a glob foreach reads the workspace; `globbed` memoises its matches
    across stages for a reader that looks at one moment, as `a2f takes` does)."""
    if stage.items:  # dvc.yaml: resolved as DVC resolves them
        return list(stage.items)
    if stage.foreach is None:
        return [Item(stage.name, None, stage.call, stage.cmd and substitute_cmd(stage.cmd, None, pipeline.params),
                     stage.deps, stage.outs, stage.params, stage.resources)]
    if stage.foreach.kind == "glob":
        pattern = stage.foreach.pattern
        if globbed is None:
            keys = glob_items(pipeline.root, pattern)
        else:
            keys = globbed[pattern] if pattern in globbed else globbed.setdefault(pattern, glob_items(pipeline.root, pattern))
    elif stage.foreach.kind == "call":
        keys = call_items(pipeline, stage)
    else:
        keys = list(stage.foreach.values)
    items = []
    for key in keys:
        item_key(stage.name, key)
        items.append(
            Item(
                stage.name,
                key,
                stage.call,
                stage.cmd and substitute_cmd(stage.cmd, key, pipeline.params),
                tuple(norm_path(stage.name, f"deps (item '{key}')", substitute(d, key)) for d in stage.deps),
                tuple(out_path(stage.name, f"outs (item '{key}')", substitute(o, key)) for o in stage.outs),
                tuple(substitute(p, key) for p in stage.params),
                stage.resources,
            )
        )
    return items
