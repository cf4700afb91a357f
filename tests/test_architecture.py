"""The shape of the code that issue 9 asks to keep: one-way imports, one home per formula.

Read from the sources with ``ast`` and plain text, nothing is imported:

- ``controller`` never imports ``planner`` (not even inside a function);
- neither ``controller`` nor ``planner`` imports ``replanning``, the loop above both
  (issue 14), except the one hook of ``swarmplan run`` (inside a function);
- module-level imports of ``controller`` and ``planner`` form no cycle;
- the region scale of [BK04] (21), (22), kappa = N - 1 or c = -2 ln(1 - p), is written
  once, in ``controller/region_geometry.py``; every other module calls it.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("controller", "planner", "replanning")


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> tuple[set[str], set[str]]:
    """(module-level, inside functions) imports of ``name`` among MODULES."""
    top: set[str] = set()
    inner: set[str] = set()
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]

    def visit(node: ast.AST, nested: bool) -> None:
        for child in ast.iter_child_nodes(node):
            deeper = nested or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            targets: list[str] = []
            if isinstance(child, ast.Import):
                targets = [alias.name for alias in child.names]
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package[: len(package) - (child.level - 1)]
                    source = ".".join(base + ([child.module] if child.module else []))
                else:
                    source = child.module or ""
                for alias in child.names:
                    sub = f"{source}.{alias.name}"
                    targets.append(sub if sub in MODULES else source)
            for target in targets:
                if target in MODULES and target != name:
                    (inner if deeper else top).add(target)
            visit(child, deeper)

    visit(ast.parse(path.read_text(encoding="utf-8")), False)
    return top, inner


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def test_the_modules_are_found() -> None:
    assert {"controller.region_geometry", "planner.problem", "planner.cli"} <= set(MODULES)
    assert "replanning.loop" in MODULES


def test_controller_never_imports_planner() -> None:
    found = [
        (name, target)
        for name, (top, inner) in GRAPH.items()
        if name.startswith("controller")
        for target in top | inner
        if target.startswith("planner")
    ]
    assert found == []


#: The modules allowed to call into ``replanning`` (inside a function): the CLI's hook.
_REPLANNING_HOOKS = {"planner.commands.run"}


def test_controller_and_planner_never_import_replanning() -> None:
    found = [
        (name, target)
        for name, (top, inner) in GRAPH.items()
        if name.startswith(("controller", "planner"))
        for target in (top if name in _REPLANNING_HOOKS else top | inner)
        if target.startswith("replanning")
    ]
    assert found == []


def test_module_level_imports_have_no_cycle() -> None:
    graph = nx.DiGraph()
    graph.add_nodes_from(MODULES)
    graph.add_edges_from((name, t) for name, (top, _) in GRAPH.items() for t in top)
    assert list(nx.simple_cycles(graph)) == []


#: Spellings of c = -2 ln(1 - p) of (22) and of kappa = N - 1 of (21) as code.
_REGION_SCALE = re.compile(
    r"-\s*2(\.0)?\s*\*\s*(math|np)\.(log\(\s*1(\.0)?\s*-|log1p\(\s*-)"
    r"|(n|n_robots)\s*-\s*1\)?\s+if\s+.*rectangle"
)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_the_region_scale_is_written_only_in_region_geometry(name: str) -> None:
    if name == "controller.region_geometry":
        assert _REGION_SCALE.search(MODULES[name].read_text(encoding="utf-8"))
        return
    code = [
        line
        for line in MODULES[name].read_text(encoding="utf-8").splitlines()
        if not line.lstrip().startswith("#")
    ]
    assert [line for line in code if _REGION_SCALE.search(line)] == []
