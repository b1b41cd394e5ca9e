"""The library's structure, read from its source: the import graph (imports
inside functions included) has no circle, no module imports another's
``_private`` name, the layers import one way only, every subpackage names its
public API, and functions fit a screen."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ("plant", "systems", "diagrams", "analysis")
# Each group imports only from groups of a lower rank; groups of one rank
# (fitting and control design) not from each other.
RANKS = {
    "hpm": 0, "hpm.plant": 1, "hpm.systems": 2, "hpm.diagrams": 3, "hpm.analysis": 4,
    "hpm.analysis.errors": 4, "hpm.analysis.output": 5, "hpm.analysis.run": 6,
    "hpm.analysis.execution": 7, "hpm.analysis.sweep": 8, "hpm.analysis.fit": 9,
    "hpm.analysis.design": 9, "hpm.analysis.paper": 10, "hpm.analysis.cli": 11,
}
MAX_FUNCTION_LINES = 60


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(("hpm",) + parts)


def _sources() -> dict:
    files = [ROOT / "__init__.py"] + [p for top in LIBRARY for p in (ROOT / top).rglob("*.py")]
    return {_module_name(p): (p, ast.parse(p.read_text(), str(p))) for p in files}


SOURCES = _sources()
PACKAGES = {name for name, (path, _) in SOURCES.items() if path.name == "__init__.py"}


def _lazy_exports(tree) -> dict:
    """``name -> submodule`` of a package's ``public_api(__name__, {...})``."""
    exports = {}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and getattr(node.func, "id", "") == "public_api"
                and len(node.args) == 2 and isinstance(node.args[1], ast.Dict)):
            for key, value in zip(node.args[1].keys, node.args[1].values):
                for element in value.elts:
                    exports[element.value] = key.value
    return exports


EXPORTS = {name: _lazy_exports(SOURCES[name][1]) for name in PACKAGES}


def _absolute(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module
    package = module if module in PACKAGES else module.rsplit(".", 1)[0]
    for _ in range(node.level - 1):
        package = package.rsplit(".", 1)[0]
    return f"{package}.{node.module}" if node.module else package


def _resolve(package: str, name: str) -> str:
    """The module ``from package import name`` reaches."""
    if f"{package}.{name}" in SOURCES:
        return f"{package}.{name}"
    if package in EXPORTS and name in EXPORTS[package]:
        relative = EXPORTS[package][name]
        return f"{package}{relative}" if relative.startswith(".") else relative
    return package


def _imports(module: str, tree):
    """``(line, target module, imported name or None)`` of every hpm import."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "hpm" and alias.name in SOURCES:
                    yield node.lineno, alias.name, None
        elif isinstance(node, ast.ImportFrom):
            source = _absolute(module, node)
            if source.split(".")[0] != "hpm":
                continue
            for alias in node.names:
                yield node.lineno, _resolve(source, alias.name), alias.name


def _graph() -> dict:
    graph = {name: set() for name in SOURCES}
    for module, (_, tree) in SOURCES.items():
        for _, target, _ in _imports(module, tree):
            if target in SOURCES and target != module:
                graph[module].add(target)
    # A package's lazy exports are not edges: it imports a submodule when one
    # of its names is used, not when it is imported.
    return graph


def _cycles(graph: dict) -> list:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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


def _group(module: str) -> str:
    parts = module.split(".")
    for length in (3, 2, 1):
        candidate = ".".join(parts[:length])
        if candidate in RANKS:
            return candidate
    raise AssertionError(f"{module} belongs to no layer of the test's RANKS")


def test_the_import_graph_has_no_circle():
    assert _cycles(_graph()) == []


def test_the_graph_sees_imports_inside_functions():
    """The checks read deferred imports too: the CLI imports its commands'
    modules inside the command functions."""
    assert "hpm.analysis.run.simulation" in _graph()["hpm.analysis.cli.run_commands"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_module_imports_another_modules_private_name():
    private = []
    for module, (path, tree) in SOURCES.items():
        for line, target, name in _imports(module, tree):
            if name and name.startswith("_") and not (name.startswith("__")
                                                      and name.endswith("__")):
                private.append(f"{path.relative_to(ROOT)}:{line} imports {name} from {target}")
        aliases = {a.asname or a.name: a.name for node in ast.walk(tree)
                   if isinstance(node, ast.Import) for a in node.names
                   if a.name.split(".")[0] == "hpm"}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                private.append(f"{path.relative_to(ROOT)}:{node.lineno} uses "
                               f"{node.value.id}.{node.attr}")
    assert private == []


def test_layers_import_one_way():
    wrong = []
    for module, (path, tree) in SOURCES.items():
        group = _group(module)
        for line, target, _ in _imports(module, tree):
            if target not in SOURCES:
                continue
            other = _group(target)
            if other != group and RANKS[other] >= RANKS[group] and not (
                    target in PACKAGES and module.startswith(target + ".")):
                wrong.append(f"{path.relative_to(ROOT)}:{line}: {group} imports {target}")
    assert wrong == []


@pytest.mark.parametrize("package", sorted(PACKAGES - {"hpm", "hpm.analysis",
                                                        "hpm.analysis.cli"}))
def test_each_subpackage_names_its_public_api(package):
    """``__all__`` from ``public_api``, each name defined in the module it names."""
    import importlib

    exports = EXPORTS[package]
    assert exports, f"{package} names no public API"
    module = importlib.import_module(package)
    assert sorted(module.__all__) == sorted(exports)
    for name in exports:
        assert getattr(module, name) is not None


def _function_lengths():
    for module, (path, tree) in SOURCES.items():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = node.body[0]
                documented = (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                              and isinstance(first.value.value, str))
                start = first.end_lineno + 1 if documented and len(node.body) > 1 else node.lineno
                yield f"{path.relative_to(ROOT)}:{node.lineno} {node.name}", \
                    node.end_lineno - start + 1


def test_functions_fit_a_screen():
    """At most 60 lines of code each, the docstring aside."""
    long = [f"{where}: {n} lines" for where, n in _function_lengths() if n > MAX_FUNCTION_LINES]
    assert long == []
