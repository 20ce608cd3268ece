"""Version of a stage's code: a hash over its module, the project modules it imports, and their packages' data files."""

from __future__ import annotations

import ast
import hashlib
import json
import sys
import time
from pathlib import Path

_cache: dict[tuple[str, int, int], tuple[str, list[str]]] = {}


def _search_path(root: Path) -> list[Path]:
    paths = [root]
    for entry in sys.path:
        p = Path(entry or ".")
        if p not in paths:
            paths.append(p)
    return paths


def _in(base: Path, module: str) -> Path | None:
    rel = Path(*module.split("."))
    for candidate in (base / rel.with_suffix(".py"), base / rel / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def find_module(module: str, root: Path) -> Path | None:
    """The source file of `module`: in the workspace or on sys.path without importing it, else through
    the import system's finders (editable installs), which runs only its parent packages' __init__."""
    for base in _search_path(root):
        found = _in(base, module)
        if found is not None:
            return found
    import importlib.util

    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _imports(path: Path, module: str) -> tuple[str, list[str]]:
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key in _cache:
        return _cache[key]
    source = path.read_bytes()
    digest = hashlib.sha256(source).hexdigest()
    names: list[str] = []
    try:
        tree = ast.parse(source)
    except SyntaxError:
        tree = ast.Module(body=[], type_ignores=[])
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1] if node.level > 1 else base
                prefix = ".".join(base)
                target = f"{prefix}.{node.module}" if node.module else prefix
            else:
                target = node.module or ""
            names.append(target)
            names.extend(f"{target}.{alias.name}" for alias in node.names)
    _cache[key] = (digest, names)
    return digest, names


_hashes: dict[tuple[str, str], tuple[str, dict[str, str]]] = {}


_loaded: set[str] = set()
CACHE = Path(".a2f") / "codever.json"  # parsed imports by (file, mtime_ns, size): later processes skip the parse
_RACY_NS = 2_000_000_000  # a file touched this recently is parsed again next time


def _load(root: Path) -> None:
    if str(root) in _loaded:
        return
    _loaded.add(str(root))
    try:
        doc = json.loads((root / CACHE).read_text(encoding="utf-8"))
        for path, mtime, size, digest, names in doc.get("files", []):
            _cache.setdefault((path, int(mtime), int(size)), (str(digest), [str(n) for n in names]))
    except (OSError, ValueError, TypeError, AttributeError):
        pass


def _save(root: Path) -> None:
    now = time.time_ns()
    rows = sorted([k[0], k[1], k[2], v[0], v[1]] for k, v in _cache.items() if now - k[1] > _RACY_NS)
    try:
        old = json.loads((root / CACHE).read_text(encoding="utf-8")).get("files")
    except (OSError, ValueError, AttributeError):
        old = None
    if rows and rows != old and (root / ".a2f").is_dir():
        from .fsutil import atomic_write_bytes

        try:
            atomic_write_bytes(root / CACHE, json.dumps({"files": rows}, separators=(",", ":")).encode(), fsync=False)
        except OSError:
            pass  # only a cache


def code_hash(call: str, root: Path) -> tuple[str, dict[str, str]]:
    """Hash of the module behind `call` plus every module of its top-level package it imports (memoised per process,
    parsed imports cached in the workspace's .a2f/)."""
    key = (call.split(":")[0], str(root))
    if key not in _hashes:
        _load(root)
        before = len(_cache)
        _hashes[key] = _code_hash(call, root)
        if len(_cache) != before:
            _save(root)
    return _hashes[key]


def _site(base: Path) -> bool:
    return any(part in ("site-packages", "dist-packages") for part in base.parts)


def _data_files(paths: list[Path]) -> dict[Path, str]:
    """Files under the `data/` folder of every package the stage's modules belong to."""
    out: dict[Path, str] = {}
    for folder in sorted({p.parent for p in paths if (p.parent / "__init__.py").is_file()}):
        data = folder / "data"
        if data.is_dir():
            for f in sorted(x for x in data.rglob("*") if x.is_file() and "__pycache__" not in x.parts):
                out[f] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def _code_hash(call: str, root: Path) -> tuple[str, dict[str, str]]:
    module = call.split(":")[0]
    top = module.split(".")[0]
    entry = find_module(module, root)
    if entry is None:
        return "missing", {}
    base = entry.parents[len(module.split(".")) - (0 if entry.name == "__init__.py" else 1)]
    # project modules are those beside the entry's top package (other packages of the checkout or workspace);
    # where that is a site folder, only the entry's own package is the project's
    project = (lambda n: n.split(".")[0] == top) if _site(base) else (lambda n: _in(base, n) is not None)
    seen: dict[str, tuple[Path, str]] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = entry if name == module else _in(base, name)  # found beside the entry, never imported
        if path is None:
            continue
        digest, imported = _imports(path, name)
        seen[name] = (path, digest)
        todo.extend(n for n in imported if n not in seen and project(n))
    for path, digest in _data_files([p for p, _ in seen.values()]).items():
        seen[f"data:{path.relative_to(base).as_posix()}"] = (path, digest)
    combined = hashlib.sha256()
    files: dict[str, str] = {}
    for name in sorted(seen):
        path, digest = seen[name]
        combined.update(f"{name}:{digest}\n".encode())
        try:
            label = str(path.relative_to(root))
        except ValueError:
            label = name
        files[label] = digest[:16]
    return combined.hexdigest()[:16], files
