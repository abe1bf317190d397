"""The systemd unit: systemd itself accepts it, and it carries the options the service relies on."""

from __future__ import annotations

import shutil
import socket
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
    assert s["OOMPolicy"] == ["continue"]  # a reload child killed for memory is a refused reload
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


def _check_config(tmp_path: Path, ros2: dict[str, object], *extra: str) -> subprocess.CompletedProcess[str]:
    import json  # JSON is YAML

    config = tmp_path / "config.yaml"
    config.write_text(json.dumps({"ros2": {"enabled": True, **ros2}}))
    return subprocess.run([sys.executable, "-m", "supervisor", "check-config", str(config), *extra],
                          capture_output=True, text=True, timeout=60, check=False)  # fmt: skip


def _real_interface() -> tuple[str, str]:
    from supervisor.runtime.unit_needs import interface_network

    for _, name in socket.if_nameindex():
        network = interface_network(name) if name != "lo" else None
        if network is not None:
            return name, network
    pytest.skip("this machine has no network interface with an IPv4 address besides lo")


def test_check_config_says_what_the_unit_needs_for_ros2_on_a_real_interface(tmp_path: Path) -> None:
    # the shipped unit allows only localhost: the fleet e-stop over eth0 never arrived, silently
    name, network = _real_interface()
    proc = _check_config(tmp_path, {"interface": name, "peers": ["10.9.8.7"]})
    assert proc.returncode == 0, proc.stderr
    assert f"systemd unit: ros2 on {name} needs IPAddressAllow={network} 239.255.0.1 10.9.8.7" in proc.stdout
    assert "--unit-drop-in" in proc.stdout


def test_ros2_on_loopback_needs_nothing_from_the_unit(tmp_path: Path) -> None:
    proc = _check_config(tmp_path, {"interface": "lo"})
    assert proc.returncode == 0 and "systemd unit" not in proc.stdout, proc.stdout


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_the_generated_drop_in_is_accepted_by_systemd_with_the_unit(tmp_path: Path) -> None:
    name, network = _real_interface()
    proc = _check_config(tmp_path, {"interface": name}, "--unit-drop-in")
    assert proc.returncode == 0, proc.stderr
    assert f"IPAddressAllow={network} 239.255.0.1" in proc.stdout.splitlines()
    script = Path(sys.executable).with_name("gesture-supervisor")
    unit = tmp_path / UNIT.name  # the drop-in's [Service] lines as systemd merges them
    text = UNIT.read_text().replace("/opt/gesture-supervisor/.venv/bin/gesture-supervisor", str(script))
    unit.write_text(text.replace("[Install]", proc.stdout.replace("[Service]", "") + "\n[Install]"))
    done = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True, text=True,
                          timeout=60, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "Unknown key" not in done.stderr and "ignoring" not in done.stderr, done.stderr
