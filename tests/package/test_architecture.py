"""The package's layout rules (docs/architecture.md): layers, no import cycles, no private
names across packages, a short top level."""

from __future__ import annotations

import ast
from pathlib import Path

import grimp
import networkx as nx
import pytest

import flowfleet
from tests.helpers import REPO

ROOT = Path(flowfleet.__file__).parent
PYPROJECT = REPO / "pyproject.toml"


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


@pytest.mark.skipif(not PYPROJECT.is_file(), reason="needs the source tree's pyproject.toml")
def test_the_import_linter_contracts_are_kept():
    from importlinter.cli import lint_imports

    assert lint_imports(config_filename=str(PYPROJECT), no_cache=True, no_logo=True) == 0


def test_no_import_cycle_between_modules():
    graph = grimp.build_graph("flowfleet", exclude_type_checking_imports=True)
    edges = nx.DiGraph()
    for module in graph.modules:
        edges.add_node(module)
        for imported in graph.find_modules_directly_imported_by(module):
            # a package's __init__ re-exporting its modules is not a cycle with them
            if not imported.startswith(module + "."):
                edges.add_edge(module, imported)
    cycles = [sorted(c) for c in nx.strongly_connected_components(edges) if len(c) > 1]
    assert cycles == []
    assert len(edges) > 100  # the graph was read (every module of the package)


def _package(module: str) -> str:
    return ".".join(module.split(".")[:2])


def test_no_private_name_is_imported_from_another_package():
    crossing = []
    for module, path in _modules().items():
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom) or node.level or not node.module:
                continue
            if not node.module.startswith("flowfleet."):
                continue
            for alias in node.names:
                private = alias.name.startswith("_") and not alias.name.startswith("__")
                if private and _package(node.module) != _package(module):
                    crossing.append(f"{module}:{node.lineno} {node.module}.{alias.name}")
    assert crossing == []


def test_the_top_level_holds_the_layers_only():
    entries = sorted(p.name for p in ROOT.iterdir() if p.name != "__pycache__")
    assert entries == ["__init__.py", "aircraft", "cli", "config", "core", "data", "engines",
                       "estimation", "figures", "groundstation", "laws", "models", "results",
                       "runs", "targets"]
