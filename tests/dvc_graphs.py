"""Stage-instance graphs as `a2f dag --items` and `dvc dag --dot` print them, for comparing the two
(used by tests/dag/test_dvc_compat.py and bench/dvc_compat.py)."""

from __future__ import annotations

import re

Graph = tuple[set[str], set[tuple[str, str]]]


def from_a2f(text: str) -> Graph:
    """Instances and (upstream, downstream) edges from `a2f dag --items`."""
    nodes: set[str] = set()
    edges: set[tuple[str, str]] = set()
    for line in text.splitlines():
        if not line.strip():
            continue
        item, _, ups = line.partition("  <- ")
        nodes.add(item)
        edges |= {(u, item) for u in ups.split(", ") if u != "-"}
    return nodes, edges


def from_dvc_dot(text: str) -> Graph:
    """Instances and edges from `dvc dag --dot`."""
    return set(re.findall(r'^"([^"]+)";$', text, re.M)), set(re.findall(r'^"([^"]+)" -> "([^"]+)";$', text, re.M))
