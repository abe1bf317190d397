"""Drives that boot when they boot: a power cycle mid-run, a drive switched on after the daemon.

Real time, all real parts in one process: :class:`ControlLoop` on the monotonic clock,
:class:`DriveBus` with its boot processes (threads of their own) on python-can's ``virtual``
bus, two simulated drives stepped on the loop's clock (as ``run --simulated-drives`` does), and
an operator who points and presses reset through the evidence source. Waits are on conditions,
never on the clock; nothing here asserts a duration.
"""

from __future__ import annotations

import itertools
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import can
import pytest

from supervisor.actuation.cia402 import DriveState
from supervisor.actuation.drive_boot import BootPhase
from supervisor.actuation.drive_bus import DriveBus
from supervisor.actuation.simulated_drive import DriveSim, DriveSimOptions
from supervisor.actuation.simulated_drives import SimulatedDrives, sdo_bus
from supervisor.files.config_file import load_config
from supervisor.runtime.control_loop import ControlLoop, MonotonicClock, TickRecord
from supervisor.vocabulary import Direction, EvidenceSample, Fault, Gesture, HandEvidence, State

POINT = HandEvidence(Gesture.POINTING, 0.95, direction=Direction.N)
_channels = itertools.count()


def wait_for(condition: Callable[[], Any], timeout: float, what: str) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Operator:
    """The evidence source: the hand the test sets, and one reset press when asked."""

    def __init__(self) -> None:
        self.hand: HandEvidence | None = None
        self.press = threading.Event()

    def poll(self, now: float) -> EvidenceSample:
        reset = self.press.is_set()
        self.press.clear()
        return EvidenceSample(evidence_t=now, hand=self.hand, reset_requested=reset)

    def close(self) -> None:
        pass


class Rig:
    """See the module docstring; ``sim_options`` per node id."""

    def __init__(self, sim_options: dict[int, dict[str, object]] | None = None) -> None:
        channel = f"reboot-{os.getpid()}-{next(_channels)}"
        self.cfg = load_config(None, overrides={"can": {"interface": "virtual", "channel": channel}})
        can_cfg = self.cfg.can
        self.sims = SimulatedDrives([
            DriveSim(
                can.Bus(interface="virtual", channel=channel),
                DriveSimOptions(node_id=n, **(sim_options or {}).get(n, {})),  # type: ignore[arg-type]
                sdo_bus=sdo_bus(can_cfg, n),
            )
            for n in (can_cfg.left_node_id, can_cfg.right_node_id)
        ])  # fmt: skip
        self.stamps: dict[int, list[float]] = {}  # arbitration id -> send stamps, as a listener sees them
        self._listener_bus = can.Bus(interface="virtual", channel=channel)
        self._notifier = can.Notifier(self._listener_bus, [self._heard])
        self.drives = DriveBus.open(can_cfg)
        self.operator = Operator()
        self.records: list[TickRecord] = []
        self._in_loop: list[Callable[[], None]] = []
        self.loop = ControlLoop(self.cfg, self.operator, self.drives, clock=self.sims.clock(MonotonicClock()),
                                observers=[self])  # fmt: skip
        self.drives.configure_drives((self.cfg.control.max_linear_mps, self.cfg.control.max_angular_radps),
                                     wait=False)  # fmt: skip
        self._runner = threading.Thread(
            target=lambda: self.loop.run(install_signal_handlers=False), daemon=True
        )
        self._runner.start()

    def _heard(self, msg: can.Message) -> None:
        self.stamps.setdefault(msg.arbitration_id, []).append(msg.timestamp)

    def on_tick(self, record: TickRecord) -> None:
        self.records.append(record)
        while self._in_loop:  # on the loop's thread: the drives are stepped there
            self._in_loop.pop(0)()

    def in_loop(self, fn: Callable[[], None]) -> None:
        self._in_loop.append(fn)

    def recent(self, fault: Fault) -> TickRecord | None:
        """The first of the last few ticks with ``fault`` active."""
        return next((r for r in self.records[-5:] if fault in r.inputs.faults), None)

    @property
    def last(self) -> TickRecord:
        return self.records[-1]

    def phase(self, node: int) -> BootPhase:
        return self.drives._boot.status(node).phase  # type: ignore[union-attr]

    def reset_and_drive(self) -> None:
        """One reset press, then pointing until both wheels turn."""
        wait_for(lambda: self.records and not self.last.inputs.faults, 30, "both drives configured, healthy")
        self.operator.hand = None
        self.operator.press.set()
        wait_for(lambda: self.last.result.state is State.IDLE, 10, "reset accepted")
        self.operator.hand = POINT
        wait_for(lambda: self.last.result.state is State.EXECUTING, 10, "executing")
        wait_for(lambda: all(s.velocity > 0 for s in self.sims.sims), 10, "both wheels turning")

    def close(self) -> None:
        self.loop.request_stop("test over")
        self._runner.join(10)
        self.loop.close()
        self.sims.close()
        self._notifier.stop()
        self._listener_bus.shutdown()


@pytest.fixture
def rigs() -> Iterator[list[Rig]]:
    made: list[Rig] = []
    yield made
    for rig in made:
        rig.close()


def test_a_drive_power_cycled_mid_run_is_configured_again_and_moves_after_one_reset(rigs: list[Rig]) -> None:
    rig = Rig()
    rigs.append(rig)
    rig.reset_and_drive()
    left = rig.sims.sims[0]
    configured_before = left.get(0x1016, 1)
    assert configured_before == 127 << 16 | 250  # the boot wrote its consumer heartbeat

    cycled_at = len(rig.records)
    cycled: list[float] = []
    rig.in_loop(lambda: (cycled.append(time.monotonic()), left.power_cycle()))  # a brown-out: EDS defaults

    def latched_since_cycle() -> TickRecord | None:  # every tick counts, not only the newest
        return next((r for r in rig.records[cycled_at:] if Fault.DRIVE_CONFIG in r.inputs.faults), None)

    latched = wait_for(latched_since_cycle, 10, "the latch")
    assert latched.result.state is State.ESTOP
    reason = latched.feedback.fault_reasons[Fault.DRIVE_CONFIG]
    assert reason.startswith("left drive (node 1) sent a boot-up message (it rebooted): "), reason
    assert "right" not in reason
    at = rig.records.index(latched)

    def cleared_after_latch() -> TickRecord | None:
        return next((r for r in rig.records[at:] if Fault.DRIVE_CONFIG not in r.inputs.faults), None)

    cleared = wait_for(cleared_after_latch, 30, "configured again")
    assert rig.phase(1) is BootPhase.CONFIGURED
    print(f"virtual bus: power cycle to configured again {cleared.now - cycled[0]:.3f} s, drive_config "
          f"latched {cleared.now - latched.now:.3f} s")  # fmt: skip
    assert left.get(0x1016, 1) == configured_before  # written again after the power cycle
    assert rig.last.result.state is State.ESTOP  # still latched: the operator decides
    wait_for(lambda: all(s.velocity == 0.0 for s in rig.sims.sims), 10, "both wheels at standstill")

    (left_boot, _) = rig.drives.setup_report.phases  # type: ignore[union-attr]
    assert (left_boot.phase, left_boot.configurations) == ("configured", 2)
    assert left_boot.cause == ""  # the boot that ran said why: see the reason above

    resets_before = sum(r.inputs.reset_requested for r in rig.records)
    rig.reset_and_drive()  # one press, and the robot moves again: no daemon restart
    assert sum(r.inputs.reset_requested for r in rig.records) == resets_before + 1
    assert left.state is DriveState.OPERATION_ENABLED


def test_a_power_cycle_after_the_boot_bus_stopped_receiving_is_configured_again(
    rigs: list[Rig], caplog: pytest.LogCaptureFixture
) -> None:
    """A link that went down ends canopen's receive thread ("Network is down") and canopen
    re-raises that error on every later send: the boot opens its bus again before it probes."""
    rig = Rig()
    rigs.append(rig)
    rig.reset_and_drive()
    network = rig.drives._boot._network  # type: ignore[union-attr]
    dead_bus, receive = network.bus, network.bus._recv_internal
    failed = threading.Event()

    def down_once(timeout: float | None) -> Any:
        if not failed.is_set():
            failed.set()
            raise can.CanOperationError("Error receiving: Network is down", 100)
        return receive(timeout)

    dead_bus._recv_internal = down_once
    wait_for(lambda: "the boot's bus stopped receiving: Error receiving: Network is down" in caplog.text, 10,
             "the boot's receive thread ended, logged")  # fmt: skip

    cycled_at = len(rig.records)
    rig.in_loop(rig.sims.sims[0].power_cycle)

    def latched() -> bool:
        return any(Fault.DRIVE_CONFIG in r.inputs.faults for r in rig.records[cycled_at:])

    wait_for(latched, 10, "the latch")
    wait_for(lambda: rig.phase(1) is BootPhase.CONFIGURED and network.bus is not dead_bus, 30,
             "configured again on a new bus")  # fmt: skip
    rig.reset_and_drive()
    rig.close()
    rigs.remove(rig)  # closed without an error raised from the ended thread


def test_a_drive_switched_on_3_s_after_the_daemon_is_configured_when_it_boots(rigs: list[Rig]) -> None:
    rig = Rig({1: {"power_on_after": 3.0}})
    rigs.append(rig)
    wait_for(lambda: rig.phase(2) is BootPhase.CONFIGURED, 30, "the right drive configured")
    assert rig.phase(1) is BootPhase.WAITING  # silent so far: waiting, the robot latched
    assert not rig.sims.sims[0].powered
    waiting = wait_for(lambda: rig.recent(Fault.DRIVE_CONFIG), 10, "drive_config while it is off")
    assert "left drive (node 1): waiting for boot-up" in waiting.feedback.fault_reasons[Fault.DRIVE_CONFIG]
    assert waiting.result.state is State.ESTOP

    wait_for(lambda: rig.phase(1) is BootPhase.CONFIGURED, 30, "the left drive configured once it booted")
    assert rig.sims.sims[0].get(0x1016, 1) == 127 << 16 | 250
    rig.reset_and_drive()


def test_the_metrics_know_every_boot_phase() -> None:
    from supervisor.daemon.metrics import BOOT_PHASES

    assert tuple(p.value for p in BootPhase) == BOOT_PHASES


def test_the_heartbeats_keep_their_configured_periods_in_real_time(rigs: list[Rig]) -> None:
    import statistics
    from itertools import pairwise

    rig = Rig()
    rigs.append(rig)
    can_cfg = rig.cfg.can
    beats = {0x700 + can_cfg.supervisor_node_id: can_cfg.nmt_heartbeat_period_s,
             rig.drives._codec.heartbeat_id: can_cfg.supervisor_heartbeat_period_s}  # fmt: skip
    wait_for(lambda: all(len(rig.stamps.get(i, [])) > 200 for i in beats), 60, "200 of each heartbeat")
    for frame_id, period in beats.items():
        gaps = sorted(b - a for a, b in pairwise(rig.stamps[frame_id][:201]))
        mean, p95 = statistics.fmean(gaps), gaps[int(0.95 * (len(gaps) - 1))]
        print(f"virtual bus 0x{frame_id:03X}: mean {mean * 1000:.2f} ms, p95 {p95 * 1000:.1f} ms, "
              f"max {gaps[-1] * 1000:.1f} ms, configured {period * 1000:g} ms")  # fmt: skip
        assert mean == pytest.approx(period, rel=0.05)


def test_a_refused_drive_is_drive_config_alone_no_heartbeat_lost(rigs: list[Rig]) -> None:
    rig = Rig({1: {"abort_writes": {0x6083: 0x08000022}}})  # it answers, and refuses a write
    rigs.append(rig)
    wait_for(lambda: rig.phase(1) is BootPhase.REFUSED and rig.phase(2) is BootPhase.CONFIGURED, 30,
             "node 1 refused, node 2 configured")  # fmt: skip
    # the configured drive goes operational (its NMT start) a few ticks later
    wait_for(lambda: rig.last.inputs.faults == {Fault.DRIVE_CONFIG}, 30, "drive_config alone")
    start = len(rig.records)
    wait_for(lambda: len(rig.records) > start + 50, 30, "50 more ticks")
    later = rig.records[start:]
    # the refused drive is heard: nothing but drive_config about it (the configured one may miss a
    # heartbeat on a loaded machine: that is its own, named, fault)
    lost = [r.feedback.fault_reasons.get(Fault.DRIVE_HEARTBEAT_LOST, "") for r in later]
    assert not any("node 1" in why for why in lost), lost
    assert all(Fault.DRIVE_CONFIG in r.inputs.faults for r in later)
    assert later[-1].feedback.fault_reasons[Fault.DRIVE_CONFIG].startswith("node 1: writing 0x6083:00")


def test_a_heartbeat_that_stops_and_comes_back_is_a_reboot_configured_again(rigs: list[Rig]) -> None:
    rig = Rig()
    rigs.append(rig)
    rig.reset_and_drive()
    right = rig.sims.sims[1]
    timeout = rig.cfg.can.drive_heartbeat_timeout_s
    quiet_from = len(rig.records)
    rig.in_loop(lambda: setattr(right.inject, "heartbeat_off", True))  # a drive reset without boot-up

    def quiet_for(seconds: float) -> bool:
        return len(rig.records) > quiet_from and rig.last.now - rig.records[quiet_from].now > seconds

    wait_for(lambda: quiet_for(2 * timeout), 10, "twice the timeout")
    rig.in_loop(lambda: setattr(right.inject, "heartbeat_off", False))

    def came_back() -> str | None:
        reasons = [r.feedback.fault_reasons.get(Fault.DRIVE_CONFIG, "") for r in rig.records[quiet_from:]]
        return next((why for why in reasons if "stopped its heartbeat for" in why), None)

    reason = wait_for(came_back, 10, "drive_config naming the heartbeat that came back")
    assert reason.startswith("right drive (node 2) stopped its heartbeat for "), reason
    assert float(reason.split("stopped its heartbeat for ")[1].split(" s")[0]) >= timeout
    wait_for(lambda: rig.phase(2) is BootPhase.CONFIGURED and not rig.last.inputs.faults, 30, "configured")
    rig.reset_and_drive()
