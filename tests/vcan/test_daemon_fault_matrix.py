"""The daemon's fault matrix on a real vcan0: stop frame on the bus, cause in status and journal.

Separate processes: the daemon (``gesture-supervisor run``), two ``hil.drive_sim`` drives and the
bus recorder (this test process). Each row injects one fault while the robot moves and checks
what an operator and the bus see: the EStop frame with the cause, no motion after it, the
daemon's ``status`` over its unix socket, the event journal, and that the daemon keeps running
latched (or exits cleanly where it must). Timing margins follow ``vcan_support`` (TCG VM).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from vcan_support import REPO, STATE_TIMEOUT_S, Proc, Rig, set_link, wait_until

pytestmark = [pytest.mark.vcan, pytest.mark.slow]

NO_HAND: dict[str, object] = {"hand": None}
POINT_N: dict[str, object] = {"hand": {"gesture": "pointing", "direction": "N", "confidence": 0.95}}
RESET = [{"t": 0.0, **NO_HAND}, {"t": 1.0, "reset": True}, {"t": 2.0, "reset": True}]
MOVING = [*RESET, {"t": 3.0, **POINT_N}]
LONG = 600.0
# the rig's 20 Hz loop needs the separation distance computed for its own control period
MATRIX_CONFIG: dict[str, object] = {"proximity": {"separation": {"control_period_s": 0.05}}}


def _start_daemon(rig: Rig, scenario: Path, extra: dict[str, Any] | None = None) -> Proc:
    merged: dict[str, Any] = {**MATRIX_CONFIG}
    for key, value in (extra or {}).items():
        merged[key] = {**merged.get(key, {}), **value}
    return rig.start_daemon(scenario, merged)


def _status(rig: Rig) -> dict[str, Any] | None:
    from supervisor.daemon.control_socket import request
    from supervisor.errors import ControlSocketError

    try:
        return request(rig.work / "control.sock", {"cmd": "status"}, timeout_s=10.0)
    except ControlSocketError:
        return None


def _wait_status(rig: Rig, predicate: Callable[[dict[str, Any]], bool], what: str) -> dict[str, Any]:
    def check() -> dict[str, Any] | None:
        status = _status(rig)
        return status if status is not None and predicate(status) else None

    found = wait_until(check, 2 * STATE_TIMEOUT_S, what, poll=0.3)
    assert isinstance(found, dict)
    return found


def _journal(rig: Rig, *args: str) -> list[dict[str, Any]]:
    done = subprocess.run(
        [sys.executable, "-m", "supervisor", "journal", "--json", "--dir", str(rig.work / "journal"), *args],
        capture_output=True, text=True, timeout=120, check=False, cwd=REPO,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in done.stdout.splitlines()]


def _moving(rig: Rig) -> Proc:
    rig.start_drives()
    daemon = _start_daemon(rig, rig.write_scenario(MOVING, LONG))
    rig.wait_heartbeat(lambda h: h.state == "executing" and h.motion_allowed, "executing")
    return daemon


def _stopped_with(rig: Rig, cause: str, since: float) -> None:
    """An EStop frame with ``cause`` after ``since``, and no motion to any drive from it on."""
    from supervisor.actuation.supervisor_frames import Cause

    wait_until(lambda: any(e.value.cause == Cause.from_text(cause) for e in rig.estops(since)),
               STATE_TIMEOUT_S, f"EStop frame ({cause})")  # fmt: skip
    first = next(e for e in rig.estops(since) if e.value.cause == Cause.from_text(cause))
    for node in rig.nodes:
        assert all(r.value.target_velocity == 0 for r in rig.rpdos(node, since=first.t)), node


@pytest.mark.parametrize(
    ("inject", "cause"),
    [("heartbeat off", "drive_heartbeat_lost"), ("fault", "drive_fault")],
    ids=["drive_heartbeat_lost", "drive_fault"],
)
def test_a_failing_drive_is_a_stop_frame_with_its_cause_in_status_and_journal(
    rig: Rig, inject: str, cause: str
) -> None:
    daemon = _moving(rig)
    drive = next(p for p in rig.procs if p.name == f"drive{rig.nodes[1]}")
    at = time.time()
    drive.signal(signal.SIGUSR2 if inject == "heartbeat off" else signal.SIGUSR1)

    _stopped_with(rig, cause, at)
    status = _wait_status(rig, lambda s: s["state"] == "estop" and cause in s["causes"], f"status {cause}")

    assert status["cause"] == cause
    faults = [r["cause"] for r in _journal(rig, "--kind", "fault")]
    assert cause in faults
    transitions = _journal(rig, "--kind", "transition")
    assert transitions[-1]["to"] == "estop" and transitions[-1]["cause"] == cause
    time.sleep(1.0)
    assert daemon.alive, daemon.tail()


def test_bus_down_and_back_is_a_latched_bus_error_in_status_and_journal(rig: Rig) -> None:
    daemon = _moving(rig)
    try:
        set_link(rig.target.channel, up=False)
    except PermissionError:
        pytest.skip("setting the link down needs CAP_NET_ADMIN (the VM runs the suite as root)")
    try:
        status = _wait_status(rig, lambda s: "bus_error" in s["faults"], "status: bus_error")
    finally:
        set_link(rig.target.channel, up=True)
    up_at = time.time()

    assert status["state"] == "estop" and daemon.alive
    assert "bus_error" in status["fault_reasons"]
    rig.wait_heartbeat(lambda h: h.state == "estop" and h.latched, "latched heartbeat after link up", up_at)
    # while down nothing reaches the bus; once up, the latched e-stop is repeated and nothing moves
    wait_until(lambda: rig.estops(up_at), STATE_TIMEOUT_S, "EStop frames after link up")
    for node in rig.nodes:
        assert all(r.value.target_velocity == 0 for r in rig.rpdos(node, since=up_at)), node
    later = _wait_status(rig, lambda s: "bus_error" not in s["faults"], "bus fault gone after link up")
    assert later["state"] == "estop" and "bus_error" in later["causes"]  # still latched until reset
    assert "bus_error" in [r["cause"] for r in _journal(rig, "--kind", "fault")]


def test_reset_over_the_socket_lands_in_idle_and_never_restarts_motion(rig: Rig) -> None:
    from supervisor.daemon.control_socket import request

    rig.start_drives()
    # no scripted reset: the operator's reset comes over the socket; the hand points throughout
    _start_daemon(rig, rig.write_scenario([{"t": 0.0, **POINT_N}], LONG))
    _wait_status(rig, lambda s: s["ready"] and not s["faults"], "drives up, no fault")
    at = time.time()

    reply = request(rig.work / "control.sock", {"cmd": "reset"}, timeout_s=30.0)

    assert reply["result"] == "accepted" and reply["state"] == "idle", reply
    idle = rig.wait_heartbeat(lambda h: h.state == "idle", "idle heartbeat", at)
    # motion only after a fresh confirmation (hold time) in executing, never in the reset tick
    for node in rig.nodes:
        first_motion = next((r for r in rig.rpdos(node, at) if r.value.target_velocity != 0), None)
        if first_motion is not None:
            executing = rig.wait_heartbeat(lambda h: h.state == "executing", "executing", at)
            assert first_motion.t >= executing.t - 0.2 and first_motion.t > idle.t
    records = _journal(rig, "--kind", "reset_request")
    assert records[-1]["result"] == "accepted" and records[-1]["user"] == "root"


def test_sigterm_sends_quick_stop_frames_and_exits_0(rig: Rig) -> None:
    from supervisor.actuation.cia402 import Controlword

    daemon = _moving(rig)
    at = time.time()
    daemon.signal(signal.SIGTERM)

    assert daemon.wait(60) == 0, daemon.tail()
    from supervisor.actuation.supervisor_frames import Cause

    for node in rig.nodes:
        words = [r.value.controlword for r in rig.rpdos(node, at)]
        assert words and words[-1] == Controlword.QUICK_STOP, words  # the last word: quick stop
    assert any(e.value.cause == Cause.SHUTDOWN for e in rig.estops(at))
    stop = _journal(rig)[-1]
    assert stop["kind"] == "stop" and stop["cause"] == "SIGTERM" and stop["exit_code"] == 0


def test_a_finished_source_stops_the_robot_and_exits_0(rig: Rig) -> None:
    rig.start_drives()
    daemon = _start_daemon(rig, rig.write_scenario(MOVING, 8.0))

    assert daemon.wait(120) == 0, daemon.tail()
    from supervisor.actuation.supervisor_frames import Cause

    assert any(e.value.cause == Cause.SHUTDOWN for e in rig.estops()), "no EStop frame at the end"
    assert _journal(rig)[-1]["cause"] == "source finished"


def test_a_corrupt_config_at_reload_is_refused_while_the_daemon_keeps_running(rig: Rig) -> None:
    daemon = _moving(rig)
    config = rig.work / "config.yaml"
    config.write_text(config.read_text() + "\ngestures: {fist: {action: hom}}\n")
    at = time.time()
    daemon.signal(signal.SIGHUP)

    status = _wait_status(rig, lambda s: s["last_reload"] is not None, "the reload verdict")

    assert status["last_reload"]["outcome"] == "refused"
    assert status["state"] == "executing"  # the old config stays in force, nothing interrupted
    # every heartbeat from the reload to past the verdict (the recording, not the newest frame)
    beats = rig.heartbeats_through(at, time.time(), "the reload verdict")
    assert {b.value.state for b in beats} == {"executing"} and daemon.alive
    assert [r["outcome"] for r in _journal(rig, "--kind", "reload")] == ["refused"]


def test_an_unwritable_journal_is_reported_and_the_robot_keeps_its_state(rig: Rig, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    rig.start_drives()
    daemon = _start_daemon(
        rig, rig.write_scenario(MOVING, LONG), {"daemon": {"journal": {"dir": str(blocker / "j")}}}
    )

    status = _wait_status(
        rig, lambda s: not s["journal"]["healthy"] and s["state"] == "executing", "executing"
    )

    assert "cannot open" in status["journal"]["last_error"] and daemon.alive


def test_stop_on_journal_failure_stops_with_stop_frames(rig: Rig, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    rig.start_drives()
    extra = {"daemon": {"journal": {"dir": str(blocker / "j"), "stop_on_journal_failure": True}}}
    daemon = _start_daemon(rig, rig.write_scenario(RESET, LONG), extra)

    assert daemon.wait(60) == 1, daemon.tail()
    assert rig.estops(), "no EStop frame"
    assert "stop_on_journal_failure is set: stopping" in daemon.log()
