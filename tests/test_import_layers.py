"""The core's imports run one way (#30 item 2): no module imports, at run time, one that imports
it back, and no package of intent_core imports another that imports it back, counting the
imports inside functions (the ones that only hid a circle). Read from the source with ast."""

from __future__ import annotations

import ast
from pathlib import Path

from intent_core.workspace import REPO_ROOT

CORE = REPO_ROOT / "intent_core"


def _module(path: Path) -> str:
    parts = list(path.relative_to(REPO_ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_imports(path: Path, known: set[str]) -> set[str]:
    """The intent_core modules ``path`` imports when it runs: at its top or in a function, not
    under ``if TYPE_CHECKING``."""
    found: set[str] = set()

    def visit(nodes: list[ast.stmt], typing_only: bool) -> None:
        for node in nodes:
            if isinstance(node, ast.If):
                guarded = typing_only or "TYPE_CHECKING" in ast.unparse(node.test)
                visit(node.body, guarded)
                visit(node.orelse, typing_only)
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("intent_core") and not typing_only:
                found.add(node.module)
                found.update(f"{node.module}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import) and not typing_only:
                found.update(alias.name for alias in node.names if alias.name.startswith("intent_core"))
            for field in ("body", "orelse", "finalbody", "handlers"):
                if not isinstance(node, ast.If) and isinstance(getattr(node, field, None), list):
                    visit([n for n in getattr(node, field) if isinstance(n, ast.stmt | ast.ExceptHandler)], typing_only)  # type: ignore[misc]

    visit(ast.parse(path.read_text(encoding="utf-8")).body, False)
    return {name for name in found if name in known}


def _graph() -> dict[str, set[str]]:
    paths = {_module(path): path for path in CORE.rglob("*.py")}
    return {module: _runtime_imports(path, set(paths)) - {module} for module, path in paths.items()}


def _package(module: str) -> str:
    return ".".join(module.split(".")[:2])


def test_no_two_core_packages_import_each_other() -> None:
    graph = _graph()
    edges = {(_package(a), _package(b)) for a, targets in graph.items() for b in targets if _package(a) != _package(b)}
    circles = sorted((a, b) for a, b in edges if (b, a) in edges and a < b)
    assert circles == [], f"packages importing each other: {circles}"


def test_no_module_imports_one_that_imports_it_back() -> None:
    graph = _graph()
    seen: set[str] = set()
    for start in graph:
        # Depth-first from each module: reaching it again is a circle.
        stack, visited = [(start, [start])], set()
        while stack:
            module, path = stack.pop()
            for target in graph[module]:
                if target == start:
                    raise AssertionError(f"an import circle: {' -> '.join([*path, start])}")
                if target not in visited:
                    visited.add(target)
                    stack.append((target, [*path, target]))
        seen.add(start)
    assert seen == set(graph)


def test_training_and_model_files_do_not_import_playback_inference() -> None:
    """The forward pass is the network's: training and the model folder do not pull in playback's
    inference (and through it VFA and resampling)."""
    graph = _graph()
    for module in ("intent_core.model.training", "intent_core.model.checkpoint"):
        assert "intent_core.model.inference" not in graph[module], module


def test_the_service_floor_sits_on_top_of_the_core() -> None:
    """Only the command line (and the pages, outside the package) call the services: no other core
    module imports them, so the services can use every part of the core without a circle."""
    graph = _graph()
    users = sorted(module for module, targets in graph.items() for target in targets if _package(target) == "intent_core.services")
    assert {_package(module) for module in users} <= {"intent_core.services", "intent_core.cli"}, users
    assert "intent_core.cli" in users, "the command line goes through the services"
