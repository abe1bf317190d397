"""The import contracts of ``pyproject.toml`` hold, under plain ``pytest`` too (not only scripts/test).

The layers (a module imports only from its own layer or below), no cycles between siblings, and no
I/O below the edges, checked transitively by import-linter. It runs in a child process: its
command line takes over the process's output streams.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# the `lint-imports` command of this interpreter's environment
_LINT = [sys.executable, "-c", "from importlinter.cli import lint_imports_command; lint_imports_command()"]


def _lint(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*_LINT, "--no-cache", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=600, check=False)  # fmt: skip


def test_every_import_contract_is_kept() -> None:
    run = _lint()
    assert run.returncode == 0, run.stdout + run.stderr
    contracts = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    assert f"{len(contracts['contracts'])} kept, 0 broken" in run.stdout  # every contract ran


def test_a_broken_contract_is_reported(tmp_path: Path) -> None:
    # the check can fail: forbid the core what it really imports (the configuration models)
    config = tmp_path / "contracts.toml"
    config.write_text(
        '[tool.importlinter]\nroot_packages = ["supervisor"]\ninclude_external_packages = true\n'
        '[[tool.importlinter.contracts]]\nname = "core without config"\ntype = "forbidden"\n'
        'source_modules = ["supervisor.core"]\nforbidden_modules = ["supervisor.config"]\n', encoding="utf-8")
    run = _lint("--config", str(config))
    assert run.returncode == 1 and "BROKEN" in run.stdout, run.stdout + run.stderr
