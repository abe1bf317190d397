"""sd_notify against a real datagram socket standing in for systemd's NOTIFY_SOCKET."""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from supervisor.config.daemon import WatchdogConfig
from supervisor.daemon.systemd_notify import SystemdNotifier, watchdog_interval_s


@pytest.fixture
def notify_socket(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(tmp_path / "notify"))
    sock.setblocking(False)
    monkeypatch.setenv("NOTIFY_SOCKET", str(tmp_path / "notify"))
    yield sock
    sock.close()


def _messages(sock: socket.socket) -> list[str]:
    out = []
    while True:
        try:
            out.append(sock.recv(4096).decode())
        except BlockingIOError:
            return out


def test_ready_watchdog_and_status_reach_systemd(notify_socket: socket.socket) -> None:
    env = {"NOTIFY_SOCKET": os.environ["NOTIFY_SOCKET"], "WATCHDOG_USEC": "2000000"}
    notifier = SystemdNotifier(WatchdogConfig(ping_fraction=0.5), env)

    notifier.ready("estop (startup)")
    notifier.tick(10.0, "estop (startup)")  # first tick pings
    notifier.tick(10.5, "estop (startup)")  # < 1 s later: nothing to say
    notifier.tick(11.0, "idle")  # ping due and status changed

    assert notifier.active and notifier.ping_period_s == 1.0
    assert _messages(notify_socket) == [
        "READY=1\nSTATUS=estop (startup)",
        "WATCHDOG=1",
        "WATCHDOG=1\nSTATUS=idle",
    ]


def test_no_watchdog_for_another_pid_or_when_disabled(notify_socket: socket.socket) -> None:
    other = {"NOTIFY_SOCKET": os.environ["NOTIFY_SOCKET"], "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": "1"}

    assert watchdog_interval_s(other, pid=os.getpid()) is None
    assert (
        SystemdNotifier(
            WatchdogConfig(enabled=False), {**other, "WATCHDOG_PID": str(os.getpid())}
        ).ping_period_s
        is None
    )


def test_without_systemd_everything_is_a_no_op() -> None:
    notifier = SystemdNotifier(WatchdogConfig(), {})

    notifier.ready("idle")
    notifier.tick(1.0, "idle")
    notifier.stopping("stopping")

    assert not notifier.active and notifier.ping_period_s is None
