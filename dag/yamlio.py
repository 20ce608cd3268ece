"""The one YAML reader: safe, bounded in input size, nesting and expanded size (aliases counted), one-line errors.

An alias (`*name`) is a reference, so a few hundred bytes of nested aliases can stand for billions of nodes
that a consumer walking, copying or serializing the tree would expand. The document's node graph is measured
before anything is constructed: each alias counts the full size of what it stands for.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import yaml

from .errors import InputError

MAX_BYTES = 64 << 20  # input size of a specification or record
MAX_DEPTH = 100  # nesting of collections (consumers walk trees recursively)
FREE_EXPANSION = 1_000_000  # expanded size allowed beyond the input's own length
_SCALAR_UNIT = 64  # a scalar weighs 1 plus its length in units of this many characters

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _children(node: yaml.Node) -> list:
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    if isinstance(node, yaml.SequenceNode):
        return node.value
    return []


def _measure(root: yaml.Node, limit: int, source: str) -> None:
    """Refuse a node graph whose expansion is over `limit`, nests deeper than MAX_DEPTH, or refers to itself."""
    done: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded size, height)
    open_: set[int] = {id(root)}
    stack: list[list] = [[root, _children(root), 0]]
    while stack:
        frame = stack[-1]
        node, kids, i = frame
        while i < len(kids) and id(kids[i]) in done:
            if len(stack) + done[id(kids[i])][1] > MAX_DEPTH:
                raise InputError(f"{source}: YAML nested deeper than {MAX_DEPTH} levels")
            i += 1
        frame[2] = i
        if i < len(kids):
            pending = kids[i]
            if id(pending) in open_:
                raise InputError(f"{source}: an alias refers to the node that holds it (recursive YAML)")
            if len(stack) >= MAX_DEPTH:
                raise InputError(f"{source}: YAML nested deeper than {MAX_DEPTH} levels")
            open_.add(id(pending))
            stack.append([pending, _children(pending), 0])
            continue
        stack.pop()
        open_.discard(id(node))
        if kids:
            size = 1 + sum(done[id(k)][0] for k in kids)
            height = 1 + max(done[id(k)][1] for k in kids)
        else:
            size = 1 + (len(node.value) // _SCALAR_UNIT if isinstance(node.value, str) else 0)
            height = 1
        if size > limit:
            raise InputError(f"{source}: YAML expands to more than {limit:,} nodes (aliases nested too far)")
        done[id(node)] = (size, height)


def _syntax(exc: yaml.YAMLError, source: str) -> InputError:
    mark = getattr(exc, "problem_mark", None)
    where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["unreadable"])[0]
    return InputError(f"{source}:{where}: invalid YAML: {problem}")


def load(text: str | bytes, source: str, max_bytes: int = MAX_BYTES) -> object:
    """The document in `text` (None when empty); InputError naming `source` when too large, nested too deep,
    expanding too far through aliases, not UTF-8, or not YAML."""
    if len(text) > max_bytes:
        raise InputError(f"{source}: larger than {max_bytes >> 20} MiB")
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    loader = _LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _measure(node, FREE_EXPANSION + len(text), source)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise _syntax(exc, source) from None
    except RecursionError:  # the pure-Python composer on deep nesting (without libyaml)
        raise InputError(f"{source}: YAML nested deeper than {MAX_DEPTH} levels") from None
    finally:
        loader.dispose()


def read_bounded(path: Path, source: str | None = None, max_bytes: int = MAX_BYTES) -> bytes:
    """The bytes of a regular file of at most `max_bytes` (a FIFO or a device in its place is refused, never waited
    on; a larger file refused from its size, and at most `max_bytes` + 1 bytes ever read); OSError passes through."""
    source = source or path.name
    chunks: list[bytes] = []
    total = 0
    with open(os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)), "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{source}: not a regular file (a FIFO, a device or a socket): not read")
        if st.st_size > max_bytes:  # refused from its size, before any byte is read
            raise InputError(f"{source}: larger than {max_bytes >> 20} MiB")
        while total <= max_bytes and (chunk := fh.read(min(1 << 20, max_bytes + 1 - total))):
            chunks.append(chunk)
            total += len(chunk)
    data = b"".join(chunks)
    if len(data) > max_bytes:  # grew after the stat
        raise InputError(f"{source}: larger than {max_bytes >> 20} MiB")
    return data


def load_file(path: Path, source: str | None = None, max_bytes: int = MAX_BYTES) -> object:
    """`load` of a regular file read through `read_bounded`; OSError passes through."""
    return load(read_bounded(path, source, max_bytes), source or path.name, max_bytes)
