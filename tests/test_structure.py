"""The package's import graph: no cycles, and data flowing one way through build.

The graph is read from the source with `ast`, not by importing, so it sees every import
statement of every module under usdrig/: module-level ones and those inside functions
(a deferred import is still a dependency; deferring it only hides a circle from the
interpreter, as `parts/neck.py` importing `rig.py` inside its rig hook did). An edge goes
to the module a statement names: `from .parts import REGISTRY` depends on
`usdrig/parts/__init__.py`, `from . import schema` on `usdrig/schema.py`. The implicit
import of a module's own parent packages is not an edge (every package that imports its
submodules in `__init__` would otherwise be a circle with each of them).
"""
from __future__ import annotations

import ast
from collections import deque
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "usdrig"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def import_graph() -> dict[str, set[str]]:
    """{module: the package modules it imports anywhere in its source}."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                edges.update(a.name for a in node.names if a.name in modules)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                for alias in node.names:
                    if f"{source}.{alias.name}" in modules:  # `from . import schema`
                        edges.add(f"{source}.{alias.name}")
                    elif source in modules:
                        edges.add(source)
        edges.discard(name)
        graph[name] = edges
    return graph


def _shortest_cycle(graph: dict[str, set[str]], start: str) -> list[str] | None:
    """The shortest import path from a module back to itself, or None."""
    previous: dict[str, str] = {}
    queue = deque(sorted(graph[start]))
    for node in queue:
        previous[node] = start
    while queue:
        node = queue.popleft()
        if node == start:
            path = [start]
            while True:
                path.append(previous[path[-1]])
                if path[-1] == start:
                    return path[::-1]
        for nxt in sorted(graph[node]):
            if nxt not in previous:
                previous[nxt] = node
                queue.append(nxt)
    return None


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's components with more than one module: each is one import circle (or several)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _transitive(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for nxt in graph[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def test_graph_reads_known_edges():
    """The reader itself: relative, package and submodule imports all resolve (else the
    cycle test below could pass on an empty graph)."""
    graph = import_graph()
    assert len(graph) > 40
    assert "usdrig.schema" in graph["usdrig"]              # from . import schema
    assert "usdrig.errors" in graph["usdrig"]              # from .errors import UsdrigError
    assert "usdrig.parts.base" in graph["usdrig.parts.arm"]
    assert "usdrig.parts.limbs" in graph["usdrig.parts.arm"]  # inside the rig hook
    assert "usdrig.parts" in graph["usdrig.rig"]           # from .parts import REGISTRY
    assert "usdrig.solve" in graph["usdrig.bake"]          # from .solve import Evaluator
    assert "usdrig.cli" in graph["usdrig.__main__"]


def test_cycle_finder_reports_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"d"}}
    assert strongly_connected(graph) == [["a", "b", "c"]]
    assert _shortest_cycle(graph, "b") == ["b", "c", "a", "b"]


def test_no_import_cycle():
    graph = import_graph()
    circles = [" -> ".join(_shortest_cycle(graph, component[0])) + f"  ({len(component)} modules in the circle: "
               f"{', '.join(component)})" for component in strongly_connected(graph)]
    assert not circles, "import cycle(s) in usdrig:\n" + "\n".join(circles)


def test_joint_planner_takes_plain_values():
    """Widgets -> joint plan -> USD layers: the skeleton planner reads a resolved value
    handed down by build, never the widget stage or its templates."""
    reached = _transitive(import_graph(), "usdrig.skeleton")
    upstream = reached & {"usdrig.widgets", "usdrig.template", "usdrig.parts", "usdrig.build", "usdrig.rig"}
    assert not upstream, f"usdrig.skeleton reaches {sorted(upstream)} through its imports"
