"""One exception tree: every error the supervisor defines derives from SupervisorError."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import supervisor.cli.simulate
from supervisor import errors
from supervisor.cli import main

REPO = Path(__file__).resolve().parents[2]


def _is_error_base(base: ast.expr) -> bool:
    return isinstance(base, ast.Name) and (base.id.endswith("Error") or base.id == "Exception")


def test_every_error_class_in_the_package_is_in_the_tree() -> None:
    outside = [
        f"{path.relative_to(REPO)}:{node.lineno} {node.name}"
        for path in sorted((REPO / "supervisor").rglob("*.py"))
        if path.name != "errors.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.ClassDef) and any(_is_error_base(b) for b in node.bases)
    ]
    assert outside == [], "define errors in supervisor/errors.py, under SupervisorError"
    classes = [c for _, c in inspect.getmembers(errors, inspect.isclass) if issubclass(c, Exception)]
    assert len(classes) >= 9
    assert all(issubclass(c, errors.SupervisorError) for c in classes)


def test_the_tree_in_the_docstring_names_every_class() -> None:
    doc = errors.__doc__ or ""
    for name, cls in inspect.getmembers(errors, inspect.isclass):
        if issubclass(cls, Exception):
            assert name in doc, name


@pytest.mark.parametrize(
    ("error", "code"),
    [(errors.SourceError("camera 7: cannot open"), 2), (errors.BusOpenError("no can0"), 1)],
)
def test_a_supervisor_error_a_command_lets_through_is_one_line(
    error: errors.SupervisorError,
    code: int,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    def fails(_args: object) -> int:
        raise error

    monkeypatch.setattr(supervisor.cli.simulate, "run", fails)
    assert main(["simulate", "x.yaml"]) == code
    assert capsys.readouterr().err == f"gesture-supervisor simulate: {error}\n"


def test_any_other_exception_is_a_bug_and_propagates(monkeypatch: pytest.MonkeyPatch) -> None:
    def fails(_args: object) -> int:
        raise ZeroDivisionError("bug")

    monkeypatch.setattr(supervisor.cli.simulate, "run", fails)
    with pytest.raises(ZeroDivisionError):
        main(["simulate", "x.yaml"])
