"""Below the edges nothing imports what reads clocks, files, devices or the network.

Walks the AST of every module the import contract ``below the edges no I/O`` names
(``pyproject.toml``: core, the pure stages, config, vocabulary, errors), with that contract's own
forbidden list: imports anywhere in the file, including inside functions (``if TYPE_CHECKING:``
blocks are skipped because they never run), and calls such as ``open`` and ``print``.
``lint-imports`` checks the same list transitively; this check sees what a function imports late.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
_CONTRACTS = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
NO_IO = next(c for c in _CONTRACTS["contracts"] if c["type"] == "forbidden" and "no I/O" in c["name"])
FORBIDDEN = frozenset(NO_IO["forbidden_modules"])
# (module, import) pairs the contract allows on purpose (its ignore_imports, each with its reason there)
EXEMPT = {tuple(part.strip() for part in rule.split("->")) for rule in NO_IO.get("ignore_imports", [])}
FORBIDDEN_CALLS = {"open", "__import__", "exec", "eval", "input", "print"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> list[Path]:
    out: list[Path] = []
    for source in NO_IO["source_modules"]:
        base = REPO / Path(*source.split("."))
        out.extend(base.rglob("*.py") if base.is_dir() else [base.with_suffix(".py")])
    return sorted(out)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _walk(node: ast.AST) -> list[ast.AST]:
    out: list[ast.AST] = []
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _is_type_checking(child):
            out.extend(n for orelse in child.orelse for n in [orelse, *_walk(orelse)])
            continue
        out.append(child)
        out.extend(_walk(child))
    return out


def imports_of(path: Path) -> list[str]:
    names = []
    for node in _walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            names.extend(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _forbidden(name: str) -> str | None:
    for bad in FORBIDDEN:
        if name == bad or name.startswith(bad + "."):
            return bad
    return None


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(REPO)))
def test_pure_module_imports(path: Path) -> None:
    rel = str(path.relative_to(REPO))
    bad = sorted({f"{name} ({hit})" for name in imports_of(path)
                  if (hit := _forbidden(name)) and (_module_name(path), hit) not in EXEMPT})
    assert bad == [], f"{rel} imports {', '.join(bad)}: below the edges modules take values, do no I/O"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(REPO)))
def test_pure_module_calls(path: Path) -> None:
    calls = sorted({
        node.func.id for node in _walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in FORBIDDEN_CALLS
    })
    assert calls == [], f"{path.relative_to(REPO)} calls {', '.join(calls)}"


def test_the_walker_sees_imports_inside_functions(tmp_path: Path) -> None:
    sample = tmp_path / "m.py"
    sample.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import os\n"
        "def f():\n    import time\n    from can import Bus\n", encoding="utf-8")
    assert [n for n in imports_of(sample) if _forbidden(n)] == ["time", "can", "can.Bus"]


def test_the_list_is_the_contracts_and_covers_files_and_yaml() -> None:
    assert {"pathlib", "ruamel", "os", "supervisor.files"} <= FORBIDDEN
    assert len(_modules()) > 40  # every package below the edges, not an empty walk
