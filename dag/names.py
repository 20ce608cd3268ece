"""Names that become paths (stage names, item keys, log files): checked or escaped here, and only here.

A stage name or an item key may come from someone else's dvc.yaml or a params list: `../../x`, `a/b`, control
characters. An item key is checked (it is substituted into paths, and stages may use it as a sub-path); a name
that becomes one file name is escaped, so that it stays one file in its folder and two names never share it.
"""

from __future__ import annotations

import hashlib
import re

from .errors import show

_SAFE = re.compile(r"[A-Za-z0-9._-]")
_MAX = 200  # bytes of one escaped name (file systems allow 255)


def file_part(name: str) -> str:
    """`name` as one file name: ASCII letters, digits, '.', '_' and '-' kept, '/' as '+', any other character's
    UTF-8 bytes as %XX; a leading '.' escaped too (never hidden, never `.` or `..`); a long one cut, with a hash of
    the whole. Different names give different file names."""
    name = name.rstrip("/") or name
    out = []
    for i, c in enumerate(name):
        if c == "/":
            out.append("+")
        elif _SAFE.fullmatch(c) and not (i == 0 and c == "."):
            out.append(c)
        else:
            out.append("".join(f"%{b:02X}" for b in c.encode("utf-8", "surrogatepass")))
    text = "".join(out) or "%"
    if len(text) > _MAX:
        digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:16]
        text = f"{text[:_MAX - 17]}~{digest}"
    return text


def log_file(stage: str, key: str | None) -> str:
    """The log's file name under logs/ for one item: `STAGE.log` or `STAGE@KEY.log`, each part escaped."""
    return f"{file_part(stage)}.log" if key is None else f"{file_part(stage)}@{file_part(key)}.log"


def key_problem(key: str) -> str | None:
    """Why an item key cannot be used (it is substituted into paths and may name a sub-path), or None."""
    if not key.strip():
        return "an empty item key"
    if "\x00" in key or "\\" in key:
        return f"item key {show(key)} holds a NUL or a backslash"
    if key.startswith("/"):
        return f"item key {show(key)} is an absolute path"
    if any(part in (".", "..") for part in key.rstrip("/").split("/")):
        return f"item key {show(key)} has a '.' or '..' part: it would name a path outside its folder"
    return None


def external(path: str) -> bool:
    """Whether a declared (normalised) path lies outside the workspace (`../...` or absolute): only dvc.yaml's deps
    may, as DVC's external dependencies."""
    return path.startswith(("../", "/")) or path.rstrip("/") == ".."
