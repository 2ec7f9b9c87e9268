"""The package's import graph: no cycles among mjassist's modules (imports inside functions
count; imports only for type checkers do not), and the geometry layer depends on nothing of the
project but its foundations (errors and argument checks)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOUNDATIONS = {"mjassist.errors", "mjassist.checks", "mjassist.arrays"}


def _modules() -> dict[str, Path]:
    mods = {}
    for p in sorted((ROOT / "mjassist").rglob("*.py")):
        name = ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        mods[name] = p
    for p in sorted((ROOT / "tasks").glob("*.py")):
        mods["mjassist.tasks" + ("" if p.stem == "__init__" else f".{p.stem}")] = p
    return mods


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    tree = ast.parse(path.read_text())
    skip = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and _is_type_checking(node)
            for child in node.body for n in ast.walk(child)}  # fmt: skip
    package = name if path.stem == "__init__" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(max(0, node.level - 1)):
                base = base.rsplit(".", 1)[0]
            module = (f"{base}.{node.module}" if node.module else base) if node.level else (node.module or "")
            for alias in node.names:
                candidate = f"{module}.{alias.name}"
                found.add(candidate if candidate in mods else module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {m for m in found if m in mods and m != name}


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(name, path, mods) for name, path in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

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
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_is_read_correctly() -> None:
    graph = _graph()
    assert "mjassist.scene.scene" in graph["mjassist.experiment.setup"]
    assert "mjassist.experiment.study" in graph["mjassist.cli"]  # an import inside a function
    # A cycle is found when there is one.
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles() -> None:
    assert _cycles(_graph()) == []


def test_geometry_imports_nothing_of_the_project_but_its_foundations() -> None:
    graph = _graph()
    for name, deps in graph.items():
        if name.startswith("mjassist.geometry"):
            outside = {d for d in deps if not d.startswith("mjassist.geometry")} - FOUNDATIONS
            assert not outside, f"{name} imports {sorted(outside)}"
    for foundation in FOUNDATIONS:
        assert graph[foundation] <= FOUNDATIONS, foundation
