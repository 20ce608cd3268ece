"""Parameters: params.yaml (and a `params:` block in pipelines.yaml), dotted keys, --set overrides."""

from __future__ import annotations

import copy
import difflib
from pathlib import Path
from typing import Any

from . import yamlio
from .errors import InputError, SpecError

_MISSING = object()


def load_yaml(path: Path, shown: str | None = None) -> Any:
    """Parse one YAML file safely and bounded (dag.yamlio), turning any fault into a one-line SpecError naming it
    (`shown`, or its name)."""
    try:
        return yamlio.load_file(path, shown or path.name)
    except InputError as exc:
        raise SpecError(str(exc)) from None


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """All dotted keys of a nested mapping, sections included."""
    out: dict[str, Any] = {}
    if isinstance(tree, dict):
        for key, value in tree.items():
            dotted = f"{prefix}.{key}" if prefix else str(key)
            out[dotted] = value
            out.update(flatten(value, dotted))
    return out


FILES_KEY = "\x00files"  # params of files other than params.yaml (dvc.yaml's `- FILE: [keys]`), keyed FILE:dotted


def get(tree: dict[str, Any], dotted: str, default: Any = _MISSING) -> Any:
    """Value at a dotted key (`FILE:dotted` for another params file); KeyError when absent and no default is given."""
    node: Any = tree
    if ":" in dotted and FILES_KEY in tree:
        fname, _, dotted = dotted.partition(":")
        node = tree[FILES_KEY].get(fname, {}) if fname in tree[FILES_KEY] else _MISSING
        if node is _MISSING:
            if default is _MISSING:
                raise KeyError(fname)
            return default
        if not dotted:
            return node
    for part in dotted.split("."):
        if isinstance(node, dict) and part in node:
            node = node[part]
        else:
            if default is _MISSING:
                raise KeyError(dotted)
            return default
    return node


def has(tree: dict[str, Any], dotted: str) -> bool:
    """Whether a dotted key exists."""
    absent = object()
    return get(tree, dotted, absent) is not absent


def closest(key: str, tree: dict[str, Any]) -> str:
    """A ' (did you mean X?)' hint for an unknown key, or ''."""
    match = difflib.get_close_matches(key, list(flatten(tree)), n=1, cutoff=0.6)
    return f" (did you mean '{match[0]}'?)" if match else ""


def parse_override(text: str) -> tuple[str, Any]:
    """Split a `key=value` override; the value is read as a YAML scalar or list."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SpecError(f"--set {text!r}: expected key=value")
    try:
        value = yamlio.load(raw, f"--set {key}") if raw.strip() else ""
    except InputError:
        value = raw
    return key, value


def apply_overrides(tree: dict[str, Any], overrides: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A copy of `tree` with `--set` overrides applied, and the overrides as a dict."""
    result = copy.deepcopy(tree)
    applied: dict[str, Any] = {}
    for text in overrides:
        key, value = parse_override(text)
        if not has(result, key):
            raise SpecError(f"--set {key}: no such param in params.yaml{closest(key, result)}")
        node = result
        parts = key.split(".")
        for part in parts[:-1]:
            node = node[part]
        node[parts[-1]] = value
        applied[key] = value
    return result, applied


def select(tree: dict[str, Any], keys: list[str]) -> dict[str, Any]:
    """The nested sub-tree holding only `keys` (dotted), for passing to a stage."""
    out: dict[str, Any] = {}
    for dotted in keys:
        value = copy.deepcopy(get(tree, dotted))
        node = out
        parts = dotted.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out
