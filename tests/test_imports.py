"""The package's module graph: every import inside casadi_tyre (module-level and function-level) is an
edge, and the graph has no cycle (layers: parameters -> ring -> model -> solvers -> results/simulation)."""

import ast
from pathlib import Path

import casadi_tyre

PACKAGE = "casadi_tyre"
ROOT = Path(casadi_tyre.__file__).resolve().parent


def module_files() -> dict[str, Path]:
    """Module name -> file for every .py file of the package (a package is its __init__.py)."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join([PACKAGE, *parts])] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST):
    """Import nodes anywhere in the tree (functions included), except under ``if TYPE_CHECKING:``,
    which never runs."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports. ``from .a import b`` is an edge to ``a.b`` when that is
    a module, else to ``a``."""
    files = module_files()
    graph = {}
    for name, path in files.items():
        is_package = path.name == "__init__.py"
        edges = set()
        for node in _imports(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                if node.level:
                    base = name.split(".") if is_package else name.split(".")[:-1]
                    base = base[:len(base) - (node.level - 1)]
                    if node.module:
                        base = base + node.module.split(".")
                    module = ".".join(base)
                else:
                    module = node.module or ""
                targets = [f"{module}.{alias.name}" if f"{module}.{alias.name}" in files else module
                           for alias in node.names]
            edges.update(t for t in targets if t in files and t != name)
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph (as a closed path), or None (depth-first search, three colours)."""
    colour = dict.fromkeys(graph, 0)  # 0 new, 1 on the current path, 2 done
    path: list[str] = []

    def visit(u):
        colour[u] = 1
        path.append(u)
        for v in sorted(graph[u]):
            if colour[v] == 1:
                return path[path.index(v):] + [v]
            if colour[v] == 0:
                found = visit(v)
                if found:
                    return found
        path.pop()
        colour[u] = 2
        return None

    for u in sorted(graph):
        if colour[u] == 0:
            found = visit(u)
            if found:
                return found
    return None


def test_graph_sees_the_package():
    graph = import_graph()
    assert {"casadi_tyre.results", "casadi_tyre.solvers.transient", "casadi_tyre.model.dynamics"} <= set(graph)
    assert "casadi_tyre.model.dynamics" in graph["casadi_tyre.solvers.transient"]
    # function-level imports count: the CLI imports the simulation inside its commands
    assert "casadi_tyre.simulation" in graph["casadi_tyre.cli.common"]


def test_cycle_finder_finds_a_function_level_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)
