"""The import contracts of ``pyproject.toml`` hold, under plain ``pytest`` too (not only scripts/test).

The layers (a module imports only from its own layer or below), no cycles between siblings, and no
I/O below the edges, checked transitively by import-linter on the installed source tree.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from importlinter.cli import lint_imports

REPO = Path(__file__).resolve().parents[2]


def test_every_import_contract_is_kept(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(REPO)  # the package is found from the repository root, as lint-imports does
    code = lint_imports(config_filename=str(REPO / "pyproject.toml"), no_cache=True, no_logo=True)
    report = capsys.readouterr().out
    assert code == 0, report
    contracts = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    assert f"{len(contracts['contracts'])} kept, 0 broken" in report  # every contract ran


def test_a_broken_contract_is_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    # the check can fail: forbid the core what it really imports (transitions)
    config = tmp_path / "contracts.toml"
    config.write_text(
        '[tool.importlinter]\nroot_packages = ["supervisor"]\ninclude_external_packages = true\n'
        '[[tool.importlinter.contracts]]\nname = "core without transitions"\ntype = "forbidden"\n'
        'source_modules = ["supervisor.core"]\nforbidden_modules = ["transitions"]\n', encoding="utf-8")
    monkeypatch.chdir(REPO)
    assert lint_imports(config_filename=str(config), no_cache=True, no_logo=True) == 1
    assert "BROKEN" in capsys.readouterr().out
