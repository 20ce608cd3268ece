"""The project's packages import one way: no module circle, and training -> dataset -> capture with dag under all."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("dag", "capture", "dataset", "training")
LAYER = {"capture": 0, "dataset": 1, "training": 2}  # a package imports only packages of a lower layer (and dag)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    """Every module of the project's packages, by dotted name."""
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((REPO / pkg).rglob("*.py"))}


def _resolve(name: str, known: set[str]) -> str | None:
    """The project module `name` stands for (a package's own module, or its longest known prefix), or None."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path, known: set[str]) -> set[str]:
    """Project modules `module` imports anywhere in its body (module level and inside functions)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            names = [f"{base}.{a.name}" for a in node.names] + [base]
        else:
            continue
        for name in names:
            target = _resolve(name, known)
            if target and target != module:
                out.add(target)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    graph = {m: _imports(m, p, known) for m, p in mods.items()}
    for m in graph:  # importing a.b.c runs a and a.b first; that edge is Python's, not a design choice
        graph[m] = {t for t in graph[m] if not m.startswith(t + ".")}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of the graph, as the modules along it, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_module_of_the_project_imports_itself_through_a_circle():
    graph = _graph()
    assert {m.partition(".")[0] for m in graph} == set(PACKAGES)
    assert "dag.ray_executor" in graph["dag.executors"]  # imported inside a function: counted
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_the_finder_sees_a_circle_when_there_is_one():
    graph = {"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}, "a.w": set()}
    assert _cycle(graph) == ["a.x", "a.y", "a.z", "a.x"]


def test_packages_import_training_to_dataset_to_capture_never_back_and_dag_none_of_them():
    bad = sorted(f"{m} -> {t}" for m, ts in _graph().items() for t in ts
                 if (src := m.partition(".")[0]) != (dst := t.partition(".")[0])
                 and (dst in LAYER and (src == "dag" or LAYER[dst] >= LAYER.get(src, -1))))
    assert bad == []


FLOW = ("ingest", "sync", "qa", "features", "shards", "views")  # dataset's stages in the order data flows


def _group(module: str) -> str | None:
    """A dataset module's group: its sub-package, or 'shared' for the modules beside them (catalog, schema, ...)."""
    parts = module.split(".")
    if parts[0] != "dataset" or len(parts) < 2:
        return None
    return parts[1] if parts[1] in FLOW else "shared"


def test_dataset_groups_import_along_the_data_flow_and_shared_modules_import_no_group():
    bad = sorted(f"{m} -> {t}" for m, ts in _graph().items() for t in ts
                 if (src := _group(m)) and (dst := _group(t)) and src != dst
                 and (src == "shared" or (dst != "shared" and FLOW.index(dst) > FLOW.index(src))))
    assert bad == []
    assert {g for m in _graph() if (g := _group(m))} == {*FLOW, "shared"}
