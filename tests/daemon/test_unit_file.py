"""The systemd unit: systemd itself accepts it, and it carries the options the service relies on."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

UNIT = Path(__file__).resolve().parents[2] / "config" / "gesture-supervisor.service"


def _settings() -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in UNIT.read_text().splitlines():
        if "=" in line and not line.lstrip().startswith("#"):
            key, value = line.split("=", 1)
            out.setdefault(key.strip(), []).append(value.strip())
    return out


def test_unit_declares_notify_watchdog_restart_user_and_hardening() -> None:
    s = _settings()

    assert s["Type"] == ["notify"] and s["Restart"] == ["on-failure"]
    assert s["WatchdogSec"] and s["ExecReload"] == ["/bin/kill -HUP $MAINPID"]
    assert s["User"] == ["gesture-supervisor"]
    for option in ("NoNewPrivileges", "ProtectHome", "PrivateTmp", "RestrictSUIDSGID"):
        assert s[option] == ["yes"], option
    assert s["ProtectSystem"] == ["strict"]
    assert set(s["RestrictAddressFamilies"][0].split()) == {
        "AF_UNIX",
        "AF_CAN",
        "AF_INET",
        "AF_INET6",
        "AF_NETLINK",
    }
    assert s["RuntimeDirectory"] == ["gesture-supervisor"] and s["StateDirectory"] == ["gesture-supervisor"]


def test_unit_bounds_memory_and_tasks() -> None:
    # a reload's alias bomb once took the daemon to 3.4 GB; idle connections once cost a thread each
    s = _settings()

    assert s["MemoryMax"] == ["1G"]
    assert 32 <= int(s["TasksMax"][0]) <= 128


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_systemd_analyze_verify_accepts_the_unit(tmp_path: Path) -> None:
    # point ExecStart at this checkout's console script: verify checks that it is executable
    script = Path(sys.executable).with_name("gesture-supervisor")
    unit = tmp_path / UNIT.name
    unit.write_text(
        UNIT.read_text().replace("/opt/gesture-supervisor/.venv/bin/gesture-supervisor", str(script))
    )

    done = subprocess.run(
        ["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=60, check=False
    )

    assert done.returncode == 0, done.stderr
    assert "Unknown key" not in done.stderr and "ignoring" not in done.stderr, done.stderr
