"""The envs modules import each other without a cycle (function-level imports included)."""

from __future__ import annotations

import ast
from pathlib import Path

import zcbf_gym.envs

ENVS = Path(zcbf_gym.envs.__file__).parent


def runtime_imports(path: Path) -> set[str]:
    """Names of the envs modules ``path`` imports at run time (not under TYPE_CHECKING)."""
    tree = ast.parse(path.read_text())
    hidden = {
        id(node)
        for branch in ast.walk(tree)
        if isinstance(branch, ast.If) and "TYPE_CHECKING" in ast.unparse(branch.test)
        for statement in branch.body
        for node in ast.walk(statement)
    }
    found = set()
    for node in ast.walk(tree):
        if id(node) in hidden:
            continue
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("zcbf_gym.envs."):
            found.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            found |= {
                a.name.split(".")[2] for a in node.names if a.name.startswith("zcbf_gym.envs.")
            }
    return found - {path.stem}


def test_no_import_cycle_among_the_envs_modules():
    graph = {path.stem: runtime_imports(path) for path in ENVS.glob("*.py")}
    assert graph["scenario"] and graph["scenario_checks"]  # the parser sees imports

    def reaches(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for name in graph.get(todo.pop(), ()):
                if name not in seen:
                    seen.add(name)
                    todo.append(name)
        return seen

    cycles = sorted(name for name in graph if name in reaches(name))
    assert cycles == []


def test_the_scenario_types_sit_below_the_pymunk_geometry():
    graph = {path.stem: runtime_imports(path) for path in ENVS.glob("*.py")}
    for low in ("shapes", "swept_area", "motion_base", "motion_registry", "path_motions"):
        assert not graph[low] & {"scenario", "geometry", "free_space", "scenario_checks"}, low
