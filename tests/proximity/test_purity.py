"""supervisor/proximity is pure: values and time in, values out (ARCHITECTURE.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "supervisor" / "proximity"
ALLOWED_ROOTS = {"__future__", "math", "dataclasses", "enum", "typing", "collections", "numpy", "filterpy"}
ALLOWED_PROJECT = ("supervisor.proximity", "supervisor.config", "supervisor.core.types")


def _imports(path: Path) -> list[str]:
    names: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
    return names


@pytest.mark.parametrize("module", sorted(PACKAGE.glob("*.py")), ids=lambda p: p.name)
def test_only_pure_imports(module: Path) -> None:
    bad = [
        name
        for name in _imports(module)
        if name.split(".")[0] not in ALLOWED_ROOTS and not name.startswith(ALLOWED_PROJECT)
    ]
    assert bad == [], f"{module.name} imports {bad}"
