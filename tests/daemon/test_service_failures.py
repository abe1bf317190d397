"""The observer failure policy (issue 10 item 3, issue 9 item 4) on the real loop with live drives.

Each test breaks one service the way a bug or the machine would (an exception in its code, a
thread that dies) and checks the policy of ``daemon/service_health.py``: that service is
reported, and status, journal, resets and the watchdog go on. Same rig as
``test_services_in_loop.py``: real loop, ``virtual`` bus, two ``hil.drive_sim`` drives.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import wait_for
from test_services_in_loop import PALM, Rig


def _broken(*_args: object, **_kwargs: object) -> None:
    raise RuntimeError("injected service bug")


@pytest.fixture
def notify(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(tmp_path / "notify"))
    sock.settimeout(0.2)
    monkeypatch.setenv("NOTIFY_SOCKET", str(tmp_path / "notify"))
    monkeypatch.setenv("WATCHDOG_USEC", "200000")
    yield sock
    sock.close()


def _pings_within(sock: socket.socket, seconds: float) -> int:
    pings = 0
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            pings += "WATCHDOG=1" in sock.recv(4096).decode()
        except TimeoutError:
            continue
    return pings


def test_a_failing_metrics_update_leaves_status_journal_reset_and_watchdog_working(
    tmp_path: Path, notify: socket.socket
) -> None:
    rig = Rig(tmp_path)
    rig.services.tick_metrics.observe = _broken  # type: ignore[method-assign]
    rig.start()
    try:
        wait_for(lambda: rig.services.notifier.is_ready, 10, "drives up (READY)")
        reset = rig.ask("reset")
        rig.wait_state("idle")
        rig.operator.hand = PALM  # e-stop from idle: no drive needs to move for this
        rig.wait_state("estop")  # status follows the loop
        status = rig.ask("status")
        pings = _pings_within(notify, 2.0)
        journaled = wait_for(lambda: [r["to"] for r in rig.journal("transition")][-1:] == ["estop"]
                             and [r["to"] for r in rig.journal("transition")], 10, "e-stop journaled")
    finally:
        rig.close()

    assert reset["result"] == "accepted"  # the operator was told what happened
    assert status["state"] == "estop" and "metrics failing" in str(status["status_line"])
    assert "metrics" in status["services"]["failing"]  # type: ignore[index]
    assert journaled[-2:] == ["idle", "estop"]  # the journal saw the reset and the e-stop
    assert pings >= 3  # 0.1 s ping period (~20 in 2 s): the watchdog is fed while metrics fail


def test_a_failing_status_snapshot_is_never_served_as_current(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    rig.start()
    try:
        wait_for(lambda: rig.services.notifier.is_ready, 10, "drives up (READY)")
        rig.services.board.publish = _broken  # type: ignore[method-assign]
        rig.ask("reset")  # a state change the old snapshot does not show

        def refused() -> dict[str, object] | None:
            answer = rig.ask("status")
            return answer if answer.get("ok") is False else None

        reply = wait_for(refused, 5, "status refused")
        alive = rig.loop.ticks
        still_ticking = wait_for(lambda: rig.loop.ticks > alive + 5, 10, "the loop ticking on")
    finally:
        rig.close()

    assert "status unavailable" in str(reply["error"]) and "status failing" in str(reply["status_line"])
    assert still_ticking


def test_a_reset_whose_bookkeeping_fails_still_tells_the_operator_the_verdict(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    rig.start()
    try:
        wait_for(lambda: rig.services.notifier.is_ready, 10, "drives up (READY)")
        rig.services.metrics.resets.labels = _broken  # type: ignore[method-assign]
        reply = rig.ask("reset")
        rig.wait_state("idle")
        status = rig.ask("status")
    finally:
        rig.close()

    assert reply["ok"] is True and reply["result"] == "accepted" and reply["state"] == "idle"
    assert status["state"] == "idle" and status["services"]["failures"]["reset"] == 1  # type: ignore[index]


def test_a_control_socket_thread_that_dies_is_reported_and_journaled(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    rig.start()
    try:
        wait_for(lambda: rig.services.notifier.is_ready, 10, "drives up (READY)")
        server = rig.services.socket._server
        assert server is not None
        server._stopping.set()  # the thread ends as if it had died
        wait_for(lambda: not rig.services.socket.alive, 5, "socket thread gone")
        line = wait_for(lambda: "socket" in str(rig.services.status()["status_line"]) and
                        rig.services.status()["status_line"], 5, "reported")  # fmt: skip
        records = rig.journal("service_failure")
        ticking = rig.loop.ticks
        still_ticking = wait_for(lambda: rig.loop.ticks > ticking + 5, 10, "the loop ticking on")
    finally:
        rig.close()

    assert "control socket down" in str(line)
    assert records and records[0]["service"] == "control_socket"
    assert still_ticking
