"""dvc.yaml read with DVC's meaning: vars and ${...} interpolation, foreach/do and matrix (one a2f item per
DVC stage instance), wdir, params from other files, outs/metrics/plots with options, always_changed, frozen.

Keys a2f has no counterpart for are kept and ignored; `notes` says which, for `a2f status` to say once.
"""

from __future__ import annotations

import itertools
import json
import posixpath
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import params as P
from .errors import SpecError

DVC_FILE = "dvc.yaml"
STAGE_KEYS = {"cmd", "deps", "outs", "params", "metrics", "plots", "wdir", "vars", "foreach", "do", "matrix",
              "always_changed", "frozen", "desc", "meta"}
TOP_KEYS = {"stages", "vars", "params", "metrics", "plots", "artifacts", "datasets"}
IGNORED_TOP = ("params", "metrics", "plots", "artifacts", "datasets")
OUT_OPTIONS = {"cache", "persist", "remote", "push", "desc", "type", "labels", "meta", "checkpoint", "x", "y",
               "template", "title", "x_label", "y_label", "header"}
_INTERP = re.compile(r"\$\{\s*([^}]*?)\s*\}")
FILES_KEY = P.FILES_KEY


class DvcError(SpecError):
    """A dvc.yaml a2f cannot read; the message names the stage and key."""


def _err(stage: str | None, key: str | None, msg: str) -> DvcError:
    where = DVC_FILE + (f": stage '{stage}'" if stage else "") + (f": key '{key}'" if key else "")
    return DvcError(f"{where}: {msg}")


@dataclass
class Instance:
    """One DVC stage instance (`train`, `build@a`, `fit@lr0.1-b2`), resolved."""

    stage: str
    key: str | None
    cmd: str
    deps: list[str]
    outs: list[str]
    params: list[str]
    desc: str = ""
    always_changed: bool = False
    frozen: bool = False
    persist: list[str] = field(default_factory=list)  # outs with `persist: true`


@dataclass
class DvcPipeline:
    """What dvc.yaml declares, resolved: instances grouped by stage, the params tree, what was ignored."""

    stages: dict[str, list[Instance]]
    params: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    foreach: dict[str, bool] = field(default_factory=dict)  # stage -> declared with foreach or matrix


def _lookup(ctx: dict[str, Any], expr: str, stage: str, key: str) -> Any:
    node: Any = ctx
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", expr):
        if part.startswith("["):
            idx = int(part[1:-1])
            if not isinstance(node, list) or idx >= len(node):
                raise _err(stage, key, f"'${{{expr}}}': no item {idx}")
            node = node[idx]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise _err(stage, key, f"'${{{expr}}}' is not defined (vars, params.yaml, item or key)")
    return node


def _text(value: Any, in_cmd: bool) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict) and in_cmd:  # DVC's dict unpacking: --key value per entry
        parts = []
        for k, v in value.items():
            if isinstance(v, bool):
                parts += [f"--{k}"] if v else [f"--no-{k}"]
            elif isinstance(v, list):
                parts += [f"--{k}", *(shlex.quote(str(x)) for x in v)]
            else:
                parts += [f"--{k}", shlex.quote(str(v))]
        return " ".join(parts)
    if isinstance(value, (dict, list)):
        return json.dumps(value)
    return str(value)


def interpolate(value: Any, ctx: dict[str, Any], stage: str, key: str) -> Any:
    """`value` with every ${expr} replaced from `ctx` (a whole-string ${expr} keeps its type)."""
    if isinstance(value, str):
        whole = _INTERP.fullmatch(value)
        if whole:
            return _lookup(ctx, whole.group(1), stage, key)
        return _INTERP.sub(lambda m: _text(_lookup(ctx, m.group(1), stage, key), key == "cmd"), value)
    if isinstance(value, list):
        return [interpolate(v, ctx, stage, key) for v in value]
    if isinstance(value, dict):
        return {interpolate(k, ctx, stage, key) if isinstance(k, str) else k: interpolate(v, ctx, stage, key)
                for k, v in value.items()}
    return value


def _read_vars_file(root: Path, spec: str, stage: str | None) -> dict[str, Any]:
    name, _, keys = spec.partition(":")
    path = (root / name).resolve()
    if not path.is_relative_to(root.resolve()):
        raise _err(stage, "vars", f"'{name}' is outside the workspace")
    if not path.is_file():
        raise _err(stage, "vars", f"'{name}': no such file")
    doc = json.loads(path.read_text(encoding="utf-8")) if name.endswith(".json") else P.load_yaml(path)
    doc = doc or {}
    if not isinstance(doc, dict):
        raise _err(stage, "vars", f"'{name}': expected a mapping")
    if keys:
        return {k: P.get(doc, k) for k in keys.split(",") if P.has(doc, k)}
    return doc


def _vars(root: Path, raw: Any, stage: str | None, ctx: dict[str, Any]) -> dict[str, Any]:
    if raw is None:
        return ctx
    if not isinstance(raw, list):
        raise _err(stage, "vars", "expected a list of files and mappings")
    out = dict(ctx)
    for entry in raw:
        if isinstance(entry, str):
            out.update(_read_vars_file(root, interpolate(entry, out, stage or "", "vars"), stage))
        elif isinstance(entry, dict):
            out.update(interpolate(entry, out, stage or "", "vars"))
        else:
            raise _err(stage, "vars", f"expected a file name or a mapping, got {entry!r}")
    return out


def _instances(name: str, body: dict, ctx: dict[str, Any]) -> list[tuple[str | None, dict, dict[str, Any]]]:
    """(key, body, context) per DVC instance of one stage."""
    if "foreach" in body and "matrix" in body:
        raise _err(name, "matrix", "a stage has foreach or matrix, not both")
    if "do" in body and "foreach" not in body:
        raise _err(name, "do", "'do' belongs to a foreach stage")
    if "foreach" in body:
        if "do" not in body or not isinstance(body["do"], dict):
            raise _err(name, "do", "a foreach stage needs a 'do' mapping")
        items = interpolate(body["foreach"], ctx, name, "foreach")
        if isinstance(items, dict):
            return [(str(k), body["do"], {**ctx, "key": k, "item": v}) for k, v in items.items()]
        if isinstance(items, list):
            return [(_key(v, i), body["do"], {**ctx, "item": v}) for i, v in enumerate(items)]
        raise _err(name, "foreach", "expected a list, a mapping or a ${...} naming one")
    if "matrix" in body:
        matrix = interpolate(body["matrix"], ctx, name, "matrix")
        if not isinstance(matrix, dict) or not all(isinstance(v, list) and v for v in matrix.values()):
            raise _err(name, "matrix", "expected a mapping of names to non-empty lists")
        rest = {k: v for k, v in body.items() if k != "matrix"}
        out = []
        for combo in itertools.product(*[list(enumerate(v)) for v in matrix.values()]):
            item = {k: v for k, (_, v) in zip(matrix, combo)}
            key = "-".join(_key(v, i, k) for k, (i, v) in zip(matrix, combo))
            out.append((key, rest, {**ctx, "item": item}))
        return out
    return [(None, body, ctx)]


def _key(value: Any, index: int, name: str = "") -> str:
    """DVC's instance name for a foreach/matrix value: the value itself when scalar, else name + index."""
    if isinstance(value, (str, int, float)) and not isinstance(value, bool):
        return str(value)
    return f"{name}{index}"


def _paths(name: str, key: str, raw: Any, wdir: str, persist: list[str] | None = None) -> list[str]:
    """Workspace-relative paths of deps/outs/metrics/plots entries (strings, or {path: options}); outs with
    `persist: true` are added to `persist` too."""
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise _err(name, key, "expected a list")
    out = []
    for entry in raw:
        keep = False
        if isinstance(entry, dict) and len(entry) == 1:
            path, opts = next(iter(entry.items()))
            if opts is not None and not isinstance(opts, dict):
                raise _err(name, key, f"'{path}': options must be a mapping")
            keep = bool((opts or {}).get("persist"))
            entry = path
        if not isinstance(entry, str) or not entry:
            raise _err(name, key, f"expected a path or {{path: options}}, got {entry!r}")
        if re.match(r"^[a-z][a-z0-9+.-]*://", entry):
            continue  # a URL (s3://, https://): not a workspace path; DVC's import/remote deps have no counterpart
        out.append(posixpath.normpath(posixpath.join(wdir, entry)) + ("/" if entry.endswith("/") else ""))
        if keep and persist is not None:
            persist.append(out[-1])
    return out


def _params(name: str, raw: Any, params: dict[str, Any], root: Path, wdir: str) -> list[str]:
    """a2f param keys: `key` (params.yaml) or `FILE:key` / `FILE:` (all of another file)."""
    keys: list[str] = []
    if raw is not None and not isinstance(raw, list):
        raise _err(name, "params", "expected a list of keys and {file: [keys]}")
    for entry in raw or []:
        if isinstance(entry, str):
            keys.append(entry)
        elif isinstance(entry, dict):
            for fname, sub in entry.items():
                if sub is not None and not (isinstance(sub, list) and all(isinstance(k, str) for k in sub)):
                    raise _err(name, "params", f"'{fname}': expected a list of keys, got {sub!r}")
                fname = posixpath.normpath(posixpath.join(wdir, str(fname)))
                if fname == "params.yaml":
                    keys += [str(k) for k in sub or []] or sorted(k for k in params if k != FILES_KEY)
                    continue
                files = params.setdefault(FILES_KEY, {})
                if fname not in files:
                    path = root / fname
                    if not path.is_file():
                        raise _err(name, "params", f"'{fname}': no such params file")
                    files[fname] = _read_vars_file(root, fname, name)
                keys += [f"{fname}:{k}" for k in sub] if sub else [f"{fname}:"]
        else:
            raise _err(name, "params", f"expected a key or {{file: [keys]}}, got {entry!r}")
    return keys


def _cmd(name: str, raw: Any, wdir: str) -> str:
    if isinstance(raw, list) and raw and all(isinstance(c, str) for c in raw):
        raw = " && ".join(raw)
    if not isinstance(raw, str) or not raw.strip():
        raise _err(name, "cmd", "expected a command or a list of commands")
    script = f"cd {shlex.quote(wdir)} && {raw}" if wdir != "." else raw
    return shlex.join(["sh", "-c", script])  # DVC runs cmd through a shell, in wdir


def _resolve(root: Path, name: str, key: str | None, body: dict, ctx: dict[str, Any], params: dict) -> Instance:
    ctx = _vars(root, body.get("vars"), name, ctx)
    body = {k: v for k, v in body.items() if k != "vars"}
    body = interpolate(body, ctx, name, "stage")
    unknown = sorted(set(body) - STAGE_KEYS)
    if unknown:
        raise _err(name, unknown[0], f"unknown key (DVC's stage keys: {', '.join(sorted(STAGE_KEYS))})")
    wdir = posixpath.normpath(str(body.get("wdir") or "."))
    if wdir.startswith("..") or wdir.startswith("/"):
        raise _err(name, "wdir", f"'{wdir}' is outside the workspace")
    persist: list[str] = []
    outs = [p for k in ("outs", "metrics", "plots") for p in _paths(name, k, body.get(k), wdir, persist)]  # all outputs
    return Instance(name, key, _cmd(name, body.get("cmd"), wdir), _paths(name, "deps", body.get("deps"), wdir), outs,
                    _params(name, body.get("params"), params, root, wdir), str(body.get("desc") or ""),
                    bool(body.get("always_changed")), bool(body.get("frozen")), persist)


def load(root: Path, params: dict[str, Any]) -> DvcPipeline:
    """Parse the workspace's dvc.yaml against the params tree (params.yaml, overrides applied)."""
    doc = P.load_yaml(root / DVC_FILE)
    if not isinstance(doc, dict):
        raise DvcError(f"{DVC_FILE}: expected a mapping with a 'stages' key")
    notes = [f"{DVC_FILE}: top-level '{k}' kept and ignored (a2f has no counterpart)" for k in IGNORED_TOP if k in doc]
    unknown = sorted(set(doc) - TOP_KEYS)
    if unknown:
        raise DvcError(f"{DVC_FILE}: unknown top-level key '{unknown[0]}' (DVC's: {', '.join(sorted(TOP_KEYS))})")
    ctx = _vars(root, doc.get("vars"), None, dict(params))
    stages: dict[str, list[Instance]] = {}
    foreach: dict[str, bool] = {}
    raw = doc.get("stages") or {}
    if not isinstance(raw, dict):
        raise DvcError(f"{DVC_FILE}: key 'stages': expected a mapping of stage names")
    for name, body in raw.items():
        if not isinstance(body, dict):
            raise _err(str(name), None, "expected a mapping")
        foreach[str(name)] = "foreach" in body or "matrix" in body
        stages[str(name)] = [_resolve(root, str(name), key, b, c, params) for key, b, c in _instances(str(name), body, ctx)]
        notes += _ignored(str(name), body.get("do", body), notes)
    return DvcPipeline(stages, params, notes, foreach)


def _ignored(name: str, body: dict, notes: list[str]) -> list[str]:
    """Notes (once per kind) for stage keys and out options a2f keeps but does not act on."""
    found: list[str] = []
    if not isinstance(body, dict):
        return found
    if "meta" in body:
        found.append(f"{DVC_FILE}: stage key 'meta' kept and ignored")
    for key in ("outs", "deps", "metrics", "plots"):
        entries = body.get(key)
        for entry in entries if isinstance(entries, list) else []:
            if isinstance(entry, dict) and len(entry) == 1 and isinstance(next(iter(entry.values())), dict):
                for opt in next(iter(entry.values())):
                    if opt == "persist":
                        continue  # honoured: the out stays in place while the command runs
                    found.append(f"{DVC_FILE}: {key} option '{opt}' kept and ignored (a2f has no cache or remote of its own)")
            elif isinstance(entry, str) and re.match(r"^[a-z][a-z0-9+.-]*://", entry):
                found.append(f"{DVC_FILE}: {key} URL entries (like '{entry}') kept and ignored (not workspace paths)")
    return [n for i, n in enumerate(found) if n not in notes and n not in found[:i]]
