"""The house's layering: each wing imports only the wings below it, and nothing imports in a circle.

docs/ARCHITECTURE.md draws the same layers.  The walk reads every import statement, also those
inside functions (a deferred import is still a dependency); imports under `if TYPE_CHECKING:`
are left out, since they never run.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: folder -> the package it is installed as (pyproject.toml and client/pyproject.toml)
FOLDERS = {"kb": "tracekb.kb", "service": "tracekb.service", "client": "tracekb.client"}

#: wing -> the wings it may import (besides itself).  A module belongs to the longest wing
#: name that prefixes it; `tracekb.kb` itself is the base: errors, files, prolog_text.
BASE = "tracekb.kb"
ALLOWED: dict[str, set[str]] = {
    "tracekb.client": set(),
    BASE: {"tracekb.client"},
    "tracekb.kb.trail": {BASE, "tracekb.client"},
    "tracekb.kb.owl": {BASE, "tracekb.client"},
    "tracekb.kb.engine": {BASE, "tracekb.kb.trail", "tracekb.kb.owl", "tracekb.client"},
    "tracekb.kb.neem": {BASE, "tracekb.kb.trail", "tracekb.kb.owl", "tracekb.kb.engine", "tracekb.client"},
    "tracekb.service": {BASE, "tracekb.kb.trail", "tracekb.kb.owl", "tracekb.kb.engine", "tracekb.kb.neem",
                        "tracekb.client"},
    "tracekb.service.ros": {BASE, "tracekb.kb.engine", "tracekb.client"},
    # the composition root wires everything together
    "tracekb.service.cli": {BASE, "tracekb.kb.trail", "tracekb.kb.owl", "tracekb.kb.engine", "tracekb.kb.neem",
                            "tracekb.client", "tracekb.service", "tracekb.service.ros"},
}

#: (importer, imported) pairs allowed against the layers, with the reason.
EXCEPTIONS = {
    # `from tracekb.kb import KnowledgeBase`, resolved on first use so that the trail loads no Prolog
    ("tracekb.kb", "tracekb.kb.engine.knowledge_base"),
    # `tracekb check` runs on the ROS node's backends, a module that imports no ROS
    ("tracekb.service.check", "tracekb.service.ros.backends"),
}


def module_name(path: Path) -> str:
    relative = path.relative_to(ROOT).with_suffix("")
    parts = list(relative.parts)
    parts[0] = FOLDERS[parts[0]]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    """The project's modules: its own files, not the copies a build leaves (`client/build/`)."""
    found: dict[str, Path] = {}
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            if not {"models", "build"} & set(path.relative_to(ROOT).parts):
                found[module_name(path)] = path
    return found


MODULES = modules()


def _type_checking_only(node: ast.If) -> bool:
    return isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


def _statements(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and _type_checking_only(node):
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        else:
            yield from _statements(node)


def imports_of(name: str) -> set[str]:
    """The tracekb modules that module `name` imports (a `from P import m` of a submodule counts as m)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in _statements(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        found.update(t for t in targets if t.startswith("tracekb."))
    return found


def wing_of(name: str) -> str:
    return max((w for w in ALLOWED if name == w or name.startswith(w + ".")), key=len)


def test_the_walk_sees_every_wing() -> None:
    wings = {wing_of(name) for name in MODULES}
    assert wings == set(ALLOWED)
    assert imports_of("tracekb.kb.engine.knowledge_base") & {n for n in MODULES if wing_of(n) == "tracekb.kb.trail"}


def test_old_top_level_names_are_gone() -> None:
    """Nothing imports the pre-namespace packages (kb, client, service, tracekb_ros)."""
    stale = set()
    for name, path in MODULES.items():
        for node in _statements(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            if isinstance(node, ast.ImportFrom) and node.level:
                continue
            stale.update(f"{name}: {n}" for n in names
                         if n.split(".")[0] in {"kb", "client", "service", "tracekb_ros", "bench"})
    assert not stale


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_go_one_way(name: str) -> None:
    wing = wing_of(name)
    wrong = sorted(target for target in imports_of(name)
                   if wing_of(target) not in ALLOWED[wing] | {wing} and (name, target) not in EXCEPTIONS)
    assert not wrong, f"{name} ({wing}) may not import {wrong}"


def test_no_import_cycles() -> None:
    graph = {name: {t for t in imports_of(name) if t in MODULES and (name, t) not in EXCEPTIONS}
             for name in MODULES}
    # a package's __init__ importing its own submodules is how packages export; the cycle
    # that matters is between sibling modules
    cycles: list[list[str]] = []
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for target in sorted(graph[node]):
            if node.startswith(target + "."):
                continue  # a submodule importing its own package's __init__
            if state.get(target) == 1:
                cycles.append(path[path.index(target):] + [target])
            elif target not in state:
                visit(target, path + [target])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)
