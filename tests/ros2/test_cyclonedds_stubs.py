"""The cyclonedds stubs (typings/, mypy's view of the [ros2] extra) agree with the installed package.

mypy reads ``typings/cyclonedds`` with or without the extra, so ``supervisor/ros2/`` type-checks
the same on a machine without DDS; this test keeps the stubs honest where the extra is installed
(mypy's ``stubtest`` imports the real modules and compares every name the stubs declare).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("cyclonedds", reason="the [ros2] extra (cyclonedds) is not installed")

REPO = Path(__file__).resolve().parents[2]
MODULES = ["cyclonedds.core", "cyclonedds.domain", "cyclonedds.pub", "cyclonedds.sub", "cyclonedds.topic",
           "cyclonedds.qos", "cyclonedds.idl"]  # fmt: skip


def test_the_stubs_match_the_installed_cyclonedds(tmp_path: Path) -> None:
    # from another directory: run in the checkout, mypy would find typings/ twice
    done = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "--ignore-missing-stub",
         "--allowlist", str(REPO / "typings" / "stubtest-allowlist.txt"), *MODULES],
        cwd=tmp_path, env={**os.environ, "MYPYPATH": str(REPO / "typings")},
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
