"""The stage graph: edges from deps that overlap other stages' outs, order, cycles, target selection."""

from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import SpecError, printable
from .spec import PIPELINE_FILE, Pipeline, StageDef


def _segments(path: str) -> list[str]:
    return [s for s in path.rstrip("/").split("/") if s]


_SPECIAL = re.compile(r"\$\{[^}]*\}|[*?\[]")
_SPANNING = ("${item}", "${item.parent}")  # item values may hold '/': these can cover several segments


def _fixed(seg: str) -> tuple[str, str, bool]:
    """A segment pattern's fixed prefix and suffix, and whether it is a pattern at all."""
    marks = list(_SPECIAL.finditer(seg))
    if not marks:
        return seg, seg, False
    return seg[: marks[0].start()], seg[marks[-1].end():], True


def _regex(seg: str) -> str:
    out, pos = [], 0
    for m in _SPECIAL.finditer(seg):
        out.append(re.escape(seg[pos:m.start()]))
        tok = m.group(0)
        out.append("." if tok == "?" else "[^/]" if tok == "[" else ".*")
        pos = m.end()
    return "".join(out) + re.escape(seg[pos:])


def _could_match(x: str, y: str, spans: bool) -> bool:
    """Whether two segment patterns can stand for the same segment (only its start, when a value may span)."""
    (px, sx, x_pat), (py, sy, y_pat) = _fixed(x), _fixed(y)
    if not (px.startswith(py) or py.startswith(px)):
        return False
    if spans:
        return True  # the rest may lie in later segments
    if not x_pat and not y_pat:
        return x == y
    if not x_pat or not y_pat:
        pattern, literal = (y, x) if not x_pat else (x, y)
        return re.fullmatch(_regex(pattern), literal) is not None
    return sx.endswith(sy) or sy.endswith(sx)


def overlap(a: str, b: str) -> bool:
    """Whether two declared paths (templates and globs allowed) can be equal or one lie inside the other.

    A templated segment is matched as a pattern by its fixed prefix and suffix: `out/per-${item}.txt`
    never meets `out/gen.txt`, while `out/${item}.txt` may (item `gen`)."""
    for x, y in zip(_segments(a), _segments(b)):
        spans = any(v in x or v in y for v in _SPANNING)
        if not _could_match(x, y, spans):
            return False
        if spans:
            return True
    return True


@dataclass
class Graph:
    """Stages in dependency order with their upstream and downstream neighbours."""

    order: list[str]
    upstream: dict[str, set[str]]
    downstream: dict[str, set[str]]

    def closure(self, names: set[str], direction: str) -> set[str]:
        """`names` plus every stage reachable upstream or downstream."""
        edges = self.upstream if direction == "up" else self.downstream
        seen = set(names)
        todo = list(names)
        while todo:
            for nxt in edges[todo.pop()]:
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen


def build(pipeline: Pipeline, check_deps: bool = True) -> Graph:
    """Check outs and deps across stages and order the stages; SpecError on any conflict (and, with `check_deps`,
    on a dep that neither exists nor is made by a stage: `a2f run` refuses it, `dag` and `status` name it)."""
    stages = list(pipeline.stages.values())
    for i, a in enumerate(stages):
        for b in stages[i + 1:]:
            for oa in a.outs:
                for ob in b.outs:
                    if overlap(oa, ob):
                        raise pipeline.error(b.name, "outs", f"'{ob}' overlaps '{oa}', an out of stage '{a.name}'")
    upstream: dict[str, set[str]] = {s.name: set() for s in stages}
    downstream: dict[str, set[str]] = {s.name: set() for s in stages}
    for s in stages:
        for dep in s.deps:
            producers = [p for p in stages if p is not s and any(overlap(dep, o) for o in p.outs)]
            if any(overlap(dep, o) for o in s.outs):
                raise pipeline.error(s.name, "deps", f"'{dep}' overlaps its own outs")
            if not producers and check_deps:
                _check_exists(pipeline, s, dep)
            for p in producers:
                upstream[s.name].add(p.name)
                downstream[p.name].add(s.name)
    if any(s.foreach and s.foreach.kind == "glob" for s in stages):
        for s in stages:
            if s.foreach and s.foreach.kind == "glob":
                for p in stages:
                    if p is not s and any(overlap(s.foreach.pattern, o) for o in p.outs):
                        upstream[s.name].add(p.name)
                        downstream[p.name].add(s.name)
    return Graph(_toposort([s.name for s in stages], upstream, pipeline.source), upstream, downstream)


def _check_exists(pipeline: Pipeline, stage: StageDef, dep: str) -> None:
    root = pipeline.root
    if "${" in dep:
        if stage.foreach is not None and stage.foreach.kind != "glob":
            from .spec import substitute

            for value in stage.foreach.values:
                concrete = substitute(dep, value)
                if not (root / concrete.rstrip("/")).exists():
                    raise pipeline.error(stage.name, "deps", f"'{concrete}' (item '{value}') does not exist and no stage makes it")
        return
    if not (root / dep.rstrip("/")).exists():
        raise pipeline.error(stage.name, "deps", f"'{dep}' does not exist and no stage makes it")


def _toposort(names: list[str], upstream: dict[str, set[str]], source: str = PIPELINE_FILE) -> list[str]:
    remaining = {n: set(upstream[n]) for n in names}
    order: list[str] = []
    while remaining:
        ready = [n for n in names if n in remaining and not remaining[n]]
        if not ready:
            raise SpecError(f"{source}: cycle between stages: {_cycle(remaining)}")
        for n in ready:
            order.append(n)
            del remaining[n]
        for deps in remaining.values():
            deps.difference_update(ready)
    return order


def _cycle(remaining: dict[str, set[str]]) -> str:
    start = next(iter(remaining))
    path = [start]
    node = start
    while True:
        node = sorted(remaining[node])[0]
        if node in path:
            loop = path[path.index(node):] + [node]
            return " -> ".join(reversed(loop))
        path.append(node)


def select(graph: Graph, targets: list[str], single: bool, downstream: bool) -> list[str]:
    """Stages to consider for a run, in order: targets plus upstream (default), only targets, or plus downstream."""
    if not targets:
        chosen = set(graph.order)
    else:
        names = set(targets)
        if single:
            chosen = names
        elif downstream:
            chosen = graph.closure(names, "down")
        else:
            chosen = graph.closure(names, "up")
    return [n for n in graph.order if n in chosen]


def render_text(pipeline: Pipeline, graph: Graph) -> str:
    """The graph as indented text, one stage a line with what it needs."""
    lines = []
    for name in graph.order:
        stage = pipeline.stages[name]
        fan = ""
        if stage.foreach:
            fan = {"list": f" [foreach {len(stage.foreach.values)}]", "param": f" [foreach param {stage.foreach.pattern}]",
                   "glob": f" [foreach glob {stage.foreach.pattern}]",
                   "call": f" [foreach call {stage.foreach.pattern}]",
                   "resolved": f" [foreach {len(stage.foreach.values)}]"}[stage.foreach.kind]
        needs = ", ".join(sorted(graph.upstream[name])) or "-"
        lines.append(printable(f"{name}{fan}  <- {needs}"))  # one line a stage, whatever its name holds
    return "\n".join(lines)


def item_needs(pipeline: Pipeline, graph: Graph) -> dict[str, set[str]]:
    """Item-level graph (`stage` or `stage@key`): each item and the items whose outs its deps overlap."""
    from .spec import expand

    items = [it for name in graph.order for it in expand(pipeline, pipeline.stages[name])]
    needs: dict[str, set[str]] = {it.id: set() for it in items}
    for it in items:
        for other in items:
            if other.stage != it.stage and any(overlap(d, o) for d in it.deps for o in other.outs):
                needs[it.id].add(other.id)
    return needs


def render_items(pipeline: Pipeline, graph: Graph) -> str:
    """The item-level graph as text, one item a line with what it needs (DVC's stage instances, for dvc.yaml)."""
    needs = item_needs(pipeline, graph)
    return "\n".join(printable(f"{item}  <- {', '.join(sorted(up)) or '-'}") for item, up in needs.items())


def render_mermaid(graph: Graph) -> str:
    """Mermaid flowchart of the stages."""
    lines = ["flowchart LR"]
    for name in graph.order:
        lines.append(f"    {name}")
        for down in sorted(graph.downstream[name], key=graph.order.index):
            lines.append(f"    {name} --> {down}")
    return "\n".join(lines)


def render_dot(graph: Graph) -> str:
    """Graphviz dot of the stages."""
    lines = ["digraph pipeline {", "    rankdir=LR;"]
    for name in graph.order:
        lines.append(f'    "{name}";')
        for down in sorted(graph.downstream[name], key=graph.order.index):
            lines.append(f'    "{name}" -> "{down}";')
    lines.append("}")
    return "\n".join(lines)
