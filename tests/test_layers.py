"""The package's imports point down its layers and never round a circle.

Layers, bottom first (a module may import its own package and any lower layer; imports under
``if TYPE_CHECKING:`` are annotations only and are not counted):

    types, utils, core -> data -> model -> tree -> planning -> sim -> metrics -> report -> viz -> tasks -> demo
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "mind"
LAYERS: tuple[tuple[str, ...], ...] = (
    ("types", "utils", "core"), ("data",), ("model",), ("tree",), ("planning",), ("sim",), ("metrics",), ("report",),
    ("viz",), ("tasks",), ("demo",),
)
RANK = {pkg: rank for rank, group in enumerate(LAYERS) for pkg in group}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def runtime_imports(tree: ast.AST) -> set[str]:
    """``mind.*`` modules imported outside ``if TYPE_CHECKING:`` blocks (anywhere in the file)."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and node.module.split(".")[0] == "mind":
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "mind")
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in ROOT.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = set()
        for target in runtime_imports(ast.parse(path.read_text(), filename=str(path))):
            while target not in modules and "." in target:  # `from mind.x import y` where y is a name
                target = target.rsplit(".", 1)[0]
            if target in modules and target != name:
                deps.add(target)
        graph[name] = deps
    return graph


def package_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_package_has_a_layer():
    packages = {package_of(m) for m in import_graph()} - {""}
    assert packages <= set(RANK), f"packages without a layer in tests/test_layers.py: {sorted(packages - set(RANK))}"


def test_imports_point_down():
    upward = sorted(
        f"{src} -> {dst}"
        for src, deps in import_graph().items() for dst in deps
        if package_of(src) and package_of(dst) and package_of(src) != package_of(dst)
        and RANK[package_of(dst)] > RANK[package_of(src)]
    )
    assert not upward, "imports that point up the layers:\n" + "\n".join(upward)


def test_no_import_cycles():
    graph = import_graph()
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(node: str) -> None:  # depth-first search; a grey node met again closes a cycle
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


@pytest.mark.parametrize("source, expected", [
    ("from mind.core import state\nif TYPE_CHECKING:\n    from mind.data import scenario\n", {"mind.core"}),
    ("def f():\n    from mind.sim.env import SimEnv\n", {"mind.sim.env"}),
    ("import numpy\nimport mind.tree.builder as b\n", {"mind.tree.builder"}),
])
def test_runtime_imports_reads_lazy_imports_and_skips_annotations(source, expected):
    assert runtime_imports(ast.parse(source)) == expected
