"""Daemon services on the real loop with live drives: READY, operator reset, reload at a safe point.

One process, all real parts: :class:`ControlLoop` on the monotonic clock, :class:`DriveBus` on
python-can's ``virtual`` bus, two ``hil.drive_sim`` drives stepped by their own thread (their
firmware), :class:`DaemonServices` with its socket, journal and sd_notify. The only stand-in is
the evidence source: the test plays the operator's hand directly (perception is not under test).
"""

from __future__ import annotations

import dataclasses
import os
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from harness import wait_for, write_yaml

from supervisor.actuation.drive_bus import DriveBus
from supervisor.actuation.simulated_drives import simulated_drives
from supervisor.daemon.bounded_server import ServerCounters
from supervisor.daemon.control_socket import MAX_REQUEST_BYTES, request
from supervisor.daemon.services import DaemonServices
from supervisor.files.config_file import load_config
from supervisor.files.journal import read_journal
from supervisor.runtime.control_loop import ControlLoop, MonotonicClock, TickRecord
from supervisor.vocabulary import Direction, EvidenceSample, Gesture, HandEvidence, State

POINT = HandEvidence(Gesture.POINTING, 0.95, direction=Direction.N)
PALM = HandEvidence(Gesture.OPEN_PALM, 0.95)


class LiveOperator:
    """Evidence source whose hand the test sets; every poll is a fresh frame."""

    def __init__(self) -> None:
        self.hand: HandEvidence | None = None

    def poll(self, now: float) -> EvidenceSample:
        return EvidenceSample(evidence_t=now, hand=self.hand)

    def close(self) -> None:
        pass


class Recorder:
    """Loop observer keeping every tick's state, command and time (what the drives were told)."""

    def __init__(self) -> None:
        self.ticks: list[tuple[State, bool]] = []
        self.times: list[float] = []  # the loop clock's time of each tick

    def on_tick(self, record: TickRecord) -> None:
        self.ticks.append((record.result.state, record.result.command.is_motion))
        self.times.append(record.now)


class Rig:
    def __init__(self, work: Path) -> None:
        channel = f"inloop-{os.getpid()}-{id(self)}"
        # the drives' watchdogs at the longest the safety design allows (1 s): a loaded machine
        # can stall this process for 0.4 s between the drives' step and the tick that ages their
        # heartbeat (seen in CI: a reset refused for drive_heartbeat_lost, so nothing executed)
        self.config_path = write_yaml(work / "config.yaml", {
            "can": {"interface": "virtual", "channel": channel,
                    "drive_heartbeat_timeout_s": 1.0, "drive_feedback_timeout_s": 1.0},
            "daemon": {
                "socket": {"path": str(work / "control.sock")},
                "metrics": {"enabled": False},
                "journal": {"dir": str(work / "journal"), "flush_interval_s": 0.05},
            },
        })  # fmt: skip
        self.config = load_config(self.config_path)
        self.operator = LiveOperator()
        self.recorder = Recorder()
        self.services = DaemonServices(self.config, self.config_path, source="test operator")
        self.services.start()
        # the drives step on the loop's clock right before each tick (as in run --simulated-drives):
        # a loop stall on a loaded machine must not read as a lost drive heartbeat here, these
        # tests are about the services (drive timing is the vcan suite's)
        self._drives = simulated_drives(self.config.can)
        self._sims = self._drives.sims
        clock = self._drives.clock(MonotonicClock())
        self.loop = ControlLoop(self.config, self.operator, DriveBus.open(self.config.can), clock=clock,
                                observers=[self.recorder])  # fmt: skip
        self.services.attach(self.loop)
        self._runner = threading.Thread(
            target=lambda: self.loop.run(install_signal_handlers=False), daemon=True
        )

    def start(self) -> Rig:
        self._runner.start()
        return self

    def close(self) -> None:
        self.loop.request_stop("test over")
        self._runner.join(10)
        self.services.stop(self.loop, 0)
        self.loop.close()
        self._drives.close()

    def ask(self, cmd: str) -> dict[str, Any]:
        return request(self.services.socket.path, {"cmd": cmd})

    def state(self) -> str:
        return str(self.services.status()["state"])

    def wait_state(self, state: str, timeout: float = 10.0) -> None:
        wait_for(lambda: self.state() == state, timeout, f"state {state}")

    def journal(self, kind: str) -> list[dict[str, object]]:
        journal = self.services.journal
        assert journal is not None and journal.flush(), "the journal writer did not flush"
        return [r for r in read_journal(journal.dir) if r["kind"] == kind]


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    rig = Rig(tmp_path)
    try:
        yield rig.start()
    finally:
        rig.close()


def test_operator_reset_clears_the_latch_but_never_restarts_motion(rig: Rig) -> None:
    wait_for(lambda: rig.services.notifier.is_ready, 10, "drives up (READY)")
    assert rig.ask("reset")["result"] == "accepted"
    rig.operator.hand = POINT
    rig.wait_state("executing")  # held for its hold time: navigate
    rig.operator.hand = PALM
    rig.wait_state("estop")
    rig.operator.hand = POINT  # the operator keeps pointing while someone resets
    seen = len(rig.recorder.ticks)  # ... and was seen pointing before the reset, not in its tick
    wait_for(lambda: len(rig.recorder.ticks) > seen + 3, 10, "the pointing hand seen in estop")

    reply = rig.ask("reset")
    ticks_at_reset = len(rig.recorder.ticks)
    # longer than the hold time on the loop's own clock: a restart would have happened by then
    until = rig.recorder.times[ticks_at_reset - 1] + rig.config.gestures.pointing.hold_s + 0.2
    wait_for(lambda: rig.recorder.times[-1] > until, 20, "a hold time of ticks after the reset")

    assert reply["result"] == "accepted" and reply["before"] == "estop" and reply["state"] == "idle"
    after = rig.recorder.ticks[ticks_at_reset - 2 :]
    assert all(not moving for _, moving in after), after  # no motion frame after the reset
    assert State.EXECUTING not in {s for s, _ in after}
    transitions = rig.journal("transition")
    i = max(n for n, r in enumerate(transitions) if r["cause"] == "reset")
    assert transitions[i]["to"] == "idle"
    assert all(r["to"] != "executing" for r in transitions[i + 1 :] if r["cause"] != "hold_elapsed")


def test_reset_refused_while_a_fault_is_active_keeps_the_latch(rig: Rig) -> None:
    wait_for(lambda: rig.services.notifier.is_ready, 10, "drives up (READY)")
    rig._sims[0].inject.silent = True  # the left drive goes quiet: its heartbeat is lost

    wait_for(lambda: "drive_heartbeat_lost" in rig.services.status()["faults"], 10, "heartbeat lost")
    reply = rig.ask("reset")

    assert reply["result"] == "refused" and "drive_heartbeat_lost" in str(reply["reason"])
    assert rig.state() == "estop"


def test_a_good_reload_waits_while_executing_and_is_applied_when_idle(rig: Rig) -> None:
    wait_for(lambda: rig.services.notifier.is_ready, 10, "drives up (READY)")
    rig.ask("reset")
    rig.operator.hand = POINT
    rig.wait_state("executing")
    data = {
        **rig.config.model_dump(mode="json", include={"can", "daemon"}),
        "proximity": {"warning_distance_m": 3.0},
    }
    write_yaml(rig.config_path, data)

    reply = rig.ask("reload")
    pending_status = rig.services.status()
    executing_config = rig.loop.config.proximity.warning_distance_m
    rig.operator.hand = None  # hand lost: back to idle, a safe point
    wait_for(lambda: rig.loop.config.proximity.warning_distance_m == 3.0, 10, "config swapped")

    assert reply["outcome"] == "pending" and reply["changed"] == ["proximity.warning_distance_m"]
    assert pending_status["reload_pending"] is True and executing_config == 2.5
    outcomes = [r["outcome"] for r in rig.journal("reload")]
    assert outcomes == ["pending", "applied"]
    rig.wait_state("idle")  # state kept: a reload neither latches nor restarts motion
    assert not rig.recorder.ticks or not rig.recorder.ticks[-1][1]  # nothing moving after it


def test_a_reload_is_parsed_in_the_validating_child_never_in_the_daemon(
    rig: Rig, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a reload validated in a thread of the daemon once held its GIL for ~10 s on a small slow
    # file (heartbeat gaps up to 2.4 s); here loading a file in this process fails loudly
    def parsed_here(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("a reload's file was parsed in the daemon's process")

    monkeypatch.setattr("supervisor.daemon.config_checks.load_config", parsed_here)
    data = {
        **rig.config.model_dump(mode="json", include={"can", "daemon"}),
        "proximity": {"warning_distance_m": 3.0},
    }
    write_yaml(rig.config_path, data)

    reply = rig.ask("reload")

    assert reply["outcome"] in ("applied", "pending"), reply
    wait_for(lambda: rig.loop.config.proximity.warning_distance_m == 3.0, 10, "config swapped")


def test_ready_and_watchdog_reach_systemd_once_the_drives_answer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(tmp_path / "notify"))
    notify.settimeout(10)
    monkeypatch.setenv("NOTIFY_SOCKET", str(tmp_path / "notify"))
    monkeypatch.setenv("WATCHDOG_USEC", "200000")
    rig = Rig(tmp_path).start()
    messages: list[str] = []
    try:

        def enough() -> bool:
            messages.append(notify.recv(4096).decode())
            return any("READY=1" in m for m in messages) and sum("WATCHDOG=1" in m for m in messages) >= 3

        wait_for(enough, 15, "READY and 3 watchdog pings")
    finally:
        rig.close()
        notify.close()

    ready = next(m for m in messages if "READY=1" in m)
    assert messages[0] == "STATUS=starting"
    assert "STATUS=estop" in ready  # latched until reset, but up
    assert messages.index(ready) > 0


def test_status_and_metrics_show_what_socket_clients_caused(rig: Rig) -> None:
    # bounded_server's counters and the answered count, as the docs promise (status `remote`)
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as raw:
        raw.connect(str(rig.services.socket.path))
        raw.sendall(b"x" * (MAX_REQUEST_BYTES + 10) + b"\n")
        raw.recv(4096)  # the refusal, then the close
    wait_for(lambda: rig.services.socket.counters.too_large >= 1, 10, "the oversized request counted")

    rig.ask("status")
    remote = rig.ask("status")["remote"]["control_socket"]  # counted before this one is answered

    fields = {f.name for f in dataclasses.fields(ServerCounters)}
    assert set(remote) == fields | {"served"}
    assert remote["too_large"] >= 1 and remote["served"] >= 1 and remote["accepted"] >= 3
    sample = rig.services.metrics.registry.get_sample_value

    def counted(kind: str) -> float:  # advanced at the status interval, from the same counters
        labels = {"source": "control_socket", "kind": kind}
        return sample("gesture_supervisor_remote_events_total", labels) or 0.0

    wait_for(lambda: counted("served") >= 2, 10, "the metric counting the served requests")
    assert counted("too_large") >= 1
