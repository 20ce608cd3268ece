"""dvc.yaml read with DVC's meaning: vars and ${...} interpolation, foreach/do and matrix (one a2f item per
DVC stage instance), wdir, params from other files, outs/metrics/plots with options, always_changed, frozen.

Keys a2f has no counterpart for are kept and ignored; `notes` says which, for `a2f status` to say once.
"""

from __future__ import annotations

import itertools
import json
import os
import posixpath
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import params as P
from .errors import SpecError
from .yamlio import read_bounded

DVC_FILE = "dvc.yaml"
STAGE_KEYS = {"cmd", "deps", "outs", "params", "metrics", "plots", "wdir", "vars", "foreach", "do", "matrix",
              "always_changed", "frozen", "desc", "meta"}
TOP_KEYS = {"stages", "vars", "params", "metrics", "plots", "artifacts", "datasets"}
IGNORED_TOP = ("params", "metrics", "plots", "artifacts", "datasets")
_URL = re.compile(r"^[a-z][a-z0-9+.-]*://")  # s3://, https://: not a workspace path
_INTERP = re.compile(r"(?<!\\)\$\{\s*([^}]*?)\s*\}")
FILES_KEY = P.FILES_KEY
MAX_TEXT = 1 << 20  # one interpolated string


class DvcError(SpecError):
    """A dvc.yaml a2f cannot read; the message names the stage and key."""


_ADDRESS = re.compile(r"^(?P<file>(?:.*/)?dvc\.yaml):(?P<name>.*)$")


def address(file: str, name: str) -> str:
    """DVC's name for a stage seen from the repository root: `name` in ./dvc.yaml, else `path/dvc.yaml:name`."""
    return name if file == DVC_FILE else f"{file}:{name}"


def file_of(stage: str) -> str:
    """The dvc.yaml (workspace-relative) that declares the stage at this address."""
    found = _ADDRESS.match(stage)
    return found["file"] if found else DVC_FILE


def _err(stage: str | None, key: str | None, msg: str) -> DvcError:
    """An error naming the file, stage and key; `stage` is an address (`path/dvc.yaml:` alone: the file's top)."""
    file, name = DVC_FILE, stage
    found = _ADDRESS.match(stage or "")
    if found:
        file, name = found["file"], found["name"] or None
    where = file + (f": stage '{name}'" if name else "") + (f": key '{key}'" if key else "")
    return DvcError(f"{where}: {msg}")


def _join(base: str, path: str, stage: str, key: str, outside_ok: bool = False) -> str:
    """`path` (relative to the workspace-relative folder `base`) relative to the workspace; refused outside it,
    unless `outside_ok` (a dep: DVC's external dependency, kept as `../...` or absolute, read and hashed only)."""
    if posixpath.isabs(path):
        if outside_ok:
            return posixpath.normpath(path)
        raise _err(stage, key, f"'{path}' is an absolute path; a2f keeps every output inside the workspace")
    joined = posixpath.normpath(posixpath.join(base, path))
    if (joined == ".." or joined.startswith("../")) and not outside_ok:
        raise _err(stage, key, f"'{path}' is outside the workspace (run a2f in the repository's root folder, "
                               "where DVC bounds paths too)")
    return joined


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
    files: list[str] = field(default_factory=list)  # the dvc.yaml files read, workspace-relative

    def specs(self) -> tuple[str, ...]:
        """Workspace-relative files no stage may write: each dvc.yaml, and the dvc.lock and params.yaml beside it
        (other params files may be a stage's output, as in DVC)."""
        beside = [posixpath.join(posixpath.dirname(f), n) for f in self.files for n in ("dvc.lock", "params.yaml")]
        return tuple(dict.fromkeys([*self.files, *beside]))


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


def _text(value: Any, in_cmd: bool, stage: str, key: str) -> str:
    """A value put into a string as DVC does: a mapping in cmd becomes `--key value` flags (nested keys dotted, true
    a bare flag, false left out, a list its values after one flag); other lists and mappings are refused."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict) and in_cmd:
        parts = []
        leaves = {k: v for k, v in P.flatten(value).items() if not isinstance(v, dict)}  # nested keys dotted
        for k, v in leaves.items():
            if isinstance(v, bool):
                parts += [f"--{k}"] if v else []
            elif isinstance(v, (list, tuple)):
                if any(isinstance(x, (list, tuple, dict)) for x in v):
                    raise _err(stage, key, f"cannot put the nested list in '{k}' into a command")
                parts += [f"--{k}", *(shlex.quote(x) if isinstance(x, str) else str(x) for x in v)] if v else []
            else:
                parts += [f"--{k}", shlex.quote(v) if isinstance(v, str) else str(v)]
        return " ".join(parts)
    if isinstance(value, (dict, list)):
        kind = "a mapping (only cmd takes one)" if isinstance(value, dict) else "a list"
        raise _err(stage, key, f"cannot put {kind} into a string")
    return str(value)


def interpolate(value: Any, ctx: dict[str, Any], stage: str, key: str) -> Any:
    """`value` with every ${expr} replaced from `ctx` (a whole-string ${expr} keeps its type)."""
    if isinstance(value, str):
        whole = _INTERP.fullmatch(value)
        if whole:
            return _lookup(ctx, whole.group(1), stage, key)
        text = _INTERP.sub(lambda m: _text(_lookup(ctx, m.group(1), stage, key), key == "cmd", stage, key), value)
        if len(text) > MAX_TEXT:  # vars built from vars double at each step: 40 lines would make terabytes
            raise _err(stage, key, f"'{value[:40]}' interpolates to more than {MAX_TEXT >> 10} KiB")
        return text.replace("\\${", "${")  # an escaped \${ is a literal ${
    if isinstance(value, list):
        return [interpolate(v, ctx, stage, key) for v in value]
    if isinstance(value, dict):
        return {interpolate(k, ctx, stage, key) if isinstance(k, str) else k: interpolate(v, ctx, stage, key)
                for k, v in value.items()}
    return value


def _read_vars_file(root: Path, spec: str, stage: str, base: str = ".", key: str = "vars") -> dict[str, Any]:
    """A vars or params file (`FILE` or `FILE:k1,k2`) relative to the folder `base`, as a mapping."""
    name, _, keys = spec.partition(":")
    rel = _join(base, name, stage, key)
    path = (root / rel).resolve()
    if not path.is_relative_to(root.resolve()):
        raise _err(stage, key, f"'{name}' is outside the workspace (a link out of it)")
    if not path.is_file():
        raise _err(stage, key, f"'{rel}': no such file")
    if name.endswith(".json"):
        try:
            doc = json.loads(read_bounded(path, rel).decode("utf-8"))
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
            raise _err(stage, key, f"'{rel}': invalid JSON ({str(exc).splitlines()[0]})") from None
    else:
        doc = P.load_yaml(path, rel)
    doc = doc or {}
    if not isinstance(doc, dict):
        raise _err(stage, key, f"'{rel}': expected a mapping")
    if keys:
        return {k: P.get(doc, k) for k in keys.split(",") if P.has(doc, k)}
    return doc


def _vars(root: Path, raw: Any, stage: str, ctx: dict[str, Any], base: str) -> dict[str, Any]:
    """`ctx` with a `vars` list added: files (relative to `base`) and inline mappings, in order."""
    if raw is None:
        return ctx
    if not isinstance(raw, list):
        raise _err(stage, "vars", "expected a list of files and mappings")
    out = dict(ctx)
    for entry in raw:
        if isinstance(entry, str):
            out.update(_read_vars_file(root, interpolate(entry, out, stage, "vars"), stage, base))
        elif isinstance(entry, dict):
            out.update(interpolate(entry, out, stage, "vars"))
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
            out.append((key, rest, {**ctx, "key": key, "item": item}))  # ${key}: the instance's name, as in DVC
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
        if _URL.match(entry):
            continue  # a URL (s3://, https://): not a workspace path; DVC's import/remote deps have no counterpart
        out.append(_join(wdir, entry, name, key, outside_ok=key == "deps") + ("/" if entry.endswith("/") else ""))
        if keep and persist is not None:
            persist.append(out[-1])
    return out


def _params(name: str, raw: Any, params: dict[str, Any], root: Path, wdir: str) -> list[str]:
    """a2f param keys: `key` (the workspace's params.yaml) or `FILE:key` / `FILE:` (all of another file); a bare key
    reads params.yaml in the stage's wdir, as DVC's do."""
    keys: list[str] = []
    if raw is not None and not isinstance(raw, list):
        raise _err(name, "params", "expected a list of keys and {file: [keys]}")
    for entry in raw or []:
        if isinstance(entry, str):
            entry = {"params.yaml": [entry]}
        if not isinstance(entry, dict):
            raise _err(name, "params", f"expected a key or {{file: [keys]}}, got {entry!r}")
        for fname, sub in entry.items():
            if sub is not None and not (isinstance(sub, list) and all(isinstance(k, str) for k in sub)):
                raise _err(name, "params", f"'{fname}': expected a list of keys, got {sub!r}")
            fname = _join(wdir, str(fname), name, "params")
            if fname == "params.yaml":
                keys += [str(k) for k in sub or []] or sorted(k for k in params if k != FILES_KEY)
                continue
            files = params.setdefault(FILES_KEY, {})
            if fname not in files and (root / fname).is_file():  # a missing file is said when the stage is checked
                files[fname] = _read_vars_file(root, fname, name, key="params")
            keys += [f"{fname}:{k}" for k in sub] if sub else [f"{fname}:"]
    return keys


def _cmd(name: str, raw: Any, wdir: str) -> str:
    if isinstance(raw, list) and raw and all(isinstance(c, str) for c in raw):
        raw = " && ".join(raw)
    if not isinstance(raw, str) or not raw.strip():
        raise _err(name, "cmd", "expected a command or a list of commands")
    script = f"cd {shlex.quote(wdir)} && {raw}" if wdir != "." else raw
    return shlex.join(["sh", "-c", script])  # DVC runs cmd through a shell, in wdir


def _resolve(root: Path, folder: str, name: str, key: str | None, body: dict, ctx: dict[str, Any],
             params: dict) -> Instance:
    """One instance: wdir (relative to the dvc.yaml's folder), then the stage's vars (relative to wdir), then the
    rest interpolated, as DVC resolves a stage."""
    raw_wdir = interpolate(body.get("wdir"), ctx, name, "wdir")
    if raw_wdir is not None and not isinstance(raw_wdir, str):
        raise _err(name, "wdir", f"expected a folder, got {raw_wdir!r}")
    wdir = _join(folder, raw_wdir or ".", name, "wdir")
    ctx = _vars(root, body.get("vars"), name, ctx, wdir)
    body = {k: interpolate(v, ctx, name, str(k)) for k, v in body.items() if k != "vars"}
    unknown = sorted(set(body) - STAGE_KEYS)
    if unknown:
        raise _err(name, unknown[0], f"unknown key (DVC's stage keys: {', '.join(sorted(STAGE_KEYS))})")
    persist: list[str] = []
    outs = [p for k in ("outs", "metrics", "plots") for p in _paths(name, k, body.get(k), wdir, persist)]  # all outputs
    return Instance(name, key, _cmd(name, body.get("cmd"), wdir), _paths(name, "deps", body.get("deps"), wdir), outs,
                    _params(name, body.get("params"), params, root, wdir), str(body.get("desc") or ""),
                    bool(body.get("always_changed")), bool(body.get("frozen")), persist)


def find(root: Path) -> list[str]:
    """Workspace-relative paths of every dvc.yaml under `root` (./dvc.yaml first, then sorted), as DVC collects a
    repository's: hidden folders and what .dvcignore names are skipped."""
    ignore = None
    if (root / ".dvcignore").is_file():
        import pathspec

        lines = (root / ".dvcignore").read_text(encoding="utf-8", errors="replace").splitlines()
        ignore = pathspec.GitIgnoreSpec.from_lines(lines)
    found = []
    for folder, dirs, files in os.walk(root):
        rel = Path(folder).relative_to(root).as_posix()
        keep = []
        for d in dirs:
            sub = d if rel == "." else f"{rel}/{d}"
            if not d.startswith(".") and not (ignore and ignore.match_file(sub + "/")):
                keep.append(d)
        dirs[:] = sorted(keep)
        if DVC_FILE in files:
            path = DVC_FILE if rel == "." else f"{rel}/{DVC_FILE}"
            if not (ignore and ignore.match_file(path)):
                found.append(path)
    return sorted(found, key=lambda f: (f != DVC_FILE, f))


def load(root: Path, params: dict[str, Any]) -> DvcPipeline:
    """Parse every dvc.yaml of the workspace against the params tree (params.yaml, overrides applied); stages of
    ./dvc.yaml keep their names, the others are `path/dvc.yaml:name`, as DVC names them from the root."""
    pipe = DvcPipeline({}, params)
    seen: set[str] = set()
    pipe.files = find(root)
    for file in pipe.files:
        _load_file(root, file, pipe, seen)
    return pipe


stage_error = _err  # for spec: errors naming the dvc.yaml of a stage address


def _load_file(root: Path, file: str, pipe: DvcPipeline, seen: set[str]) -> None:
    """Add one dvc.yaml's stages to `pipe`; its top-level vars and ${...} read its own folder's params.yaml."""
    top = address(file, "")  # the file's own top level, for errors: "" for ./dvc.yaml
    doc = P.load_yaml(root / file, file)
    if doc is None:
        return  # an empty dvc.yaml declares nothing, as for DVC
    if not isinstance(doc, dict):
        raise DvcError(f"{file}: expected a mapping with a 'stages' key")
    unknown = sorted(set(doc) - TOP_KEYS)
    if unknown:
        raise DvcError(f"{file}: unknown top-level key '{unknown[0]}' (DVC's: {', '.join(sorted(TOP_KEYS))})")
    _note(pipe, seen, file, [f"top-level '{k}' kept and ignored (a2f has no counterpart)" for k in IGNORED_TOP if k in doc])
    folder = posixpath.dirname(file) or "."
    ctx = dict(pipe.params) if folder == "." else _folder_params(root, folder, top)
    ctx = _vars(root, doc.get("vars"), top, ctx, folder)
    raw = doc.get("stages") or {}
    if not isinstance(raw, dict):
        raise DvcError(f"{file}: key 'stages': expected a mapping of stage names")
    for name, body in raw.items():
        name = address(file, str(name))
        if not isinstance(body, dict):
            raise _err(name, None, "expected a mapping")
        pipe.foreach[name] = "foreach" in body or "matrix" in body
        instances = [_resolve(root, folder, name, key, b, c, pipe.params) for key, b, c in _instances(name, body, ctx)]
        if instances:  # a foreach over nothing has no instances, as in DVC
            pipe.stages[name] = instances
        _note(pipe, seen, file, _ignored(body.get("do", body)))


def _folder_params(root: Path, folder: str, top: str) -> dict[str, Any]:
    """The params.yaml beside a sub-folder's dvc.yaml, for its ${...} (empty when there is none)."""
    path = f"{folder}/params.yaml"
    return _read_vars_file(root, path, top, key="params") if (root / path).is_file() else {}


def _note(pipe: DvcPipeline, seen: set[str], file: str, kinds: list[str]) -> None:
    """Say each kind of ignored key once, naming the first file it was seen in."""
    for kind in kinds:
        if kind not in seen:
            seen.add(kind)
            pipe.notes.append(f"{file}: {kind}")


def _ignored(body: dict) -> list[str]:
    """Kinds of stage keys and out options a2f keeps but does not act on, in one stage body."""
    found: list[str] = []
    if not isinstance(body, dict):
        return found
    if "meta" in body:
        found.append("stage key 'meta' kept and ignored")
    for key in ("outs", "deps", "metrics", "plots"):
        entries = body.get(key)
        for entry in entries if isinstance(entries, list) else []:
            if isinstance(entry, dict) and len(entry) == 1 and isinstance(next(iter(entry.values())), dict):
                for opt in next(iter(entry.values())):
                    if opt == "persist":
                        continue  # honoured: the out stays in place while the command runs
                    found.append(f"{key} option '{opt}' kept and ignored (a2f has no cache or remote of its own)")
            elif isinstance(entry, str) and _URL.match(entry):
                found.append(f"{key} URL entries (like '{entry}') kept and ignored (not workspace paths)")
    return found
