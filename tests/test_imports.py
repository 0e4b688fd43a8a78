"""
The import graph of ``sb3_robust`` has no cycle.

Every module of the package is read (``pkgutil`` finds them, ``ast`` reads them: nothing is executed), and each
module-level ``import``/``from`` statement naming an ``sb3_robust`` module becomes an edge. Importing ``a.b.c``
runs the ``__init__`` of ``a.b`` first, so the edge goes to the packages on the way too (except the importer's own
packages, which are already being imported). Imports inside functions run later, when the function is called, and
``if TYPE_CHECKING:`` blocks never run: neither counts.
"""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import sb3_robust

PACKAGE = "sb3_robust"


def _modules() -> dict[str, Path]:
    """Every module of the package: dotted name → source file (a package's is its ``__init__.py``)."""
    root = Path(sb3_robust.__file__).parent
    modules = {PACKAGE: root / "__init__.py"}
    for info in pkgutil.walk_packages([str(root)], prefix=f"{PACKAGE}."):
        relative = Path(*info.name.split(".")[1:])
        modules[info.name] = root / relative / "__init__.py" if info.ispkg else (root / relative).with_suffix(".py")
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _module_level_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """The import statements that run when the module is imported (class bodies run too; functions do not)."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(statements: list[ast.stmt]) -> None:
        for statement in statements:
            if isinstance(statement, (ast.Import, ast.ImportFrom)):
                found.append(statement)
            elif isinstance(statement, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            elif isinstance(statement, ast.If):
                if not _is_type_checking(statement.test):
                    visit(statement.body)
                visit(statement.orelse)
            elif isinstance(statement, ast.Try):
                visit(statement.body)
                for handler in statement.handlers:
                    visit(handler.body)
                visit(statement.orelse)
                visit(statement.finalbody)
            elif isinstance(statement, (ast.With, ast.ClassDef, ast.For, ast.While)):
                visit(statement.body)

    visit(tree.body)
    return found


def _targets(module: str, is_package: bool, statement: ast.Import | ast.ImportFrom, known: set[str]) -> set[str]:
    """The sb3_robust modules one import statement names (a ``from X import name`` names ``X.name`` if a module)."""
    names: set[str] = set()
    if isinstance(statement, ast.Import):
        names = {alias.name for alias in statement.names}
    else:
        if statement.level:  # relative: from the importer's package, up level - 1 packages
            base = module.split(".") if is_package else module.split(".")[:-1]
            base = base[: len(base) - (statement.level - 1)]
            source = ".".join([*base, statement.module] if statement.module else base)
        else:
            source = statement.module or ""
        names = {source}
        names |= {f"{source}.{alias.name}" for alias in statement.names if f"{source}.{alias.name}" in known}
    targets = set()
    for name in names:
        if name != PACKAGE and not name.startswith(f"{PACKAGE}."):
            continue
        parts = name.split(".")
        # the packages on the way run their __init__ first, except the importer's own (already being imported)
        for depth in range(1, len(parts) + 1):
            prefix = ".".join(parts[:depth])
            is_own = module == prefix or module.startswith(f"{prefix}.")
            if prefix in known and not is_own:
                targets.add(prefix)
    return targets


def import_graph() -> dict[str, set[str]]:
    """Module → the sb3_robust modules its module-level imports run."""
    modules = _modules()
    known = set(modules)
    graph = {}
    for module, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        is_package = path.name == "__init__.py"
        edges: set[str] = set()
        for statement in _module_level_imports(tree):
            edges |= _targets(module, is_package, statement, known)
        graph[module] = edges - {module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]``, or None (depth-first search, white/grey/black)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return [*path[path.index(target) :], target]
            if target not in state:
                cycle = visit(target)
                if cycle is not None:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle is not None:
                return cycle
    return None


def test_the_walk_sees_the_package() -> None:
    """The graph holds the modules and the edges we know of (a walk that found nothing would prove nothing)."""
    graph = import_graph()
    assert {"sb3_robust.wrappers.parameters", "sb3_robust.zoo.cli", "sb3_robust.envs.random_barrier"} <= set(graph)
    assert "sb3_robust.common.checks" in graph["sb3_robust.envs.random_barrier"]
    assert "sb3_robust.common" in graph["sb3_robust.envs.random_barrier"]  # the package __init__ on the way
    assert "sb3_robust.wrappers.parameters" in graph["sb3_robust.wrappers"]


def test_find_cycle_finds_one() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(graph) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle() -> None:
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_layers() -> None:
    """The layers, lowest first: common, envs, wrappers (module-level imports only go down)."""
    graph = import_graph()
    for module, targets in graph.items():
        if module.startswith("sb3_robust.common"):
            assert not {t for t in targets if t.startswith(("sb3_robust.envs", "sb3_robust.wrappers"))}, module
        if module.startswith("sb3_robust.envs"):
            assert not {t for t in targets if t.startswith("sb3_robust.wrappers")}, module


def test_envs_never_import_wrappers() -> None:
    """Not even inside a function: the environments are the lower layer (sb3_robust/envs/__init__.py)."""
    root = Path(sb3_robust.__file__).parent / "envs"
    for path in root.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_robust.wrappers"):
                raise AssertionError(f"{path.name} imports {node.module} (line {node.lineno})")
            if isinstance(node, ast.Import):
                assert not any(alias.name.startswith("sb3_robust.wrappers") for alias in node.names), path.name


def test_an_evaluation_worker_imports_no_report_modules() -> None:
    """``sb3_robust.evaluation`` imports its modules on first use: a grid worker does not load the plots or statistics."""
    code = (
        "import sys; import sb3_robust.evaluation.grid; "
        "print(sorted(m for m in ('matplotlib', 'sb3_robust.evaluation.statistics', 'sb3_robust.evaluation.plots', "
        "'sb3_robust.evaluation.report') if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
    from sb3_robust.evaluation import cvar, evaluate_robustness  # the public names still resolve

    assert callable(cvar) and callable(evaluate_robustness)
