"""No module of the package imports itself back through others (function-level imports
included, ``TYPE_CHECKING`` blocks not): every runtime import circle is a test failure."""

from __future__ import annotations

import ast
from pathlib import Path

import zcbf_gym

PACKAGE = Path(zcbf_gym.__file__).parent


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in PACKAGE.rglob("*.py")}


def runtime_imports(path: Path) -> set[str]:
    """The package modules ``path`` imports at run time. ``from pkg import name`` counts as
    an import of the submodule ``pkg.name`` where there is one, else of ``pkg`` itself."""
    tree = ast.parse(path.read_text())
    hidden = {
        id(node)
        for branch in ast.walk(tree)
        if isinstance(branch, ast.If) and "TYPE_CHECKING" in ast.unparse(branch.test)
        for statement in branch.body
        for node in ast.walk(statement)
    }
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in hidden:
            continue
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                found.add(submodule if submodule in MODULES else node.module)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
    return {name for name in found if name in MODULES} - {_module_name(path)}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        for target in graph[module]:
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            group = []
            while not group or group[-1] != module:
                group.append(stack.pop())
            if len(group) > 1:
                cycles.append(sorted(group))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return cycles


def test_the_cycle_finder_finds_a_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert import_cycles(graph) == [["a", "b", "c"]]


def test_no_runtime_import_circle_in_the_package() -> None:
    graph = {name: runtime_imports(path) for name, path in MODULES.items()}
    assert graph["zcbf_gym.control.filter"]  # the parser sees the imports
    assert import_cycles(graph) == []


def test_the_scenario_types_sit_below_the_pymunk_geometry() -> None:
    """Shapes, swept areas and motions import none of the modules that build on them, so a
    scenario value type never needs pymunk (and the old scenario circle cannot return)."""
    envs = "zcbf_gym.envs."
    above = {envs + name for name in ("scenario", "geometry", "free_space", "scenario_checks")}
    for low in ("shapes", "swept_area", "motion_base", "motion_registry", "path_motions"):
        assert not runtime_imports(MODULES[envs + low]) & above, low
