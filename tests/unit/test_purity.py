"""The pure packages import nothing that reads clocks, files, devices or the network.

Walks the AST of every module in ``supervisor/core``, ``supervisor/smoothing``,
``supervisor/gestures`` and ``supervisor/proximity`` (imports anywhere in the file, including
inside functions; ``if TYPE_CHECKING:`` blocks are skipped because they never run).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PURE_PACKAGES = ("core", "smoothing", "gestures", "proximity", "safety")

FORBIDDEN = {
    # perception and bus edges
    "cv2", "mediapipe", "can", "canopen", "cantools",
    # clocks, threads, processes, I/O, network
    "time", "threading", "multiprocessing", "concurrent", "asyncio", "subprocess", "signal", "socket",
    "selectors", "ssl", "http", "urllib", "requests", "os", "shutil", "tempfile", "io", "glob",
    "logging.handlers", "sdnotify", "prometheus_client", "importlib", "ctypes", "sched", "datetime",
    # the edge packages of this project and the file-reading config loader
    "supervisor.perception", "supervisor.actuation", "supervisor.runtime", "supervisor.cli",
    "supervisor.config.loader", "supervisor.config.yaml_lines",
}
# (module, import) pairs allowed on purpose, with the reason
EXEMPT = {
    # load_scenario(path) is the one setup-path function of the core; it reads through yaml_lines
    ("supervisor/core/simulation.py", "supervisor.config.yaml_lines"),
}
FORBIDDEN_CALLS = {"open", "__import__", "exec", "eval", "input", "print"}


def _modules() -> list[Path]:
    return sorted(p for pkg in PURE_PACKAGES for p in (REPO / "supervisor" / pkg).rglob("*.py"))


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
                  if (hit := _forbidden(name)) and (rel, hit) not in EXEMPT})
    assert bad == [], f"{rel} imports {', '.join(bad)}: pure modules take values and `now`, do no I/O"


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
