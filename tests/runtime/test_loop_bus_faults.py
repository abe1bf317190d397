"""Bus errors, forged resets and CAN fuzz against the whole loop on a real python-can bus."""

from __future__ import annotations

import errno
import random

import can
import pytest

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.cia402 import Controlword
from supervisor.actuation.supervisor_frames import ResetFields, crc8_j1850
from supervisor.vocabulary import Direction, Fault, Gesture, HandEvidence, State

from .harness import StaticSource, build_harness

POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)


class DownableBus:
    """The daemon's real bus with a switch that makes it behave like a SocketCAN interface set down.

    Fake on purpose: this host has no kernel CAN, so ``ip link set vcan0 down`` cannot run here.
    While down, ``send`` raises ``OSError(ENETDOWN)`` as SocketCAN does and received frames are lost.
    (The vcan suite in the VM sets the real interface down.)
    """

    def __init__(self, bus: can.BusABC) -> None:
        self._bus = bus
        self.down = False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.down:
            raise OSError(errno.ENETDOWN, "Network is down")
        self._bus.send(msg, timeout)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        msg = self._bus.recv(timeout)
        return None if self.down else msg

    def shutdown(self) -> None:
        self._bus.shutdown()


def _healthy_and_reset(h, source: StaticSource) -> None:  # type: ignore[no-untyped-def]
    h.run_until(lambda r: not (r.inputs.faults & {Fault.DRIVE_HEARTBEAT_LOST}))
    source.reset_next = True
    h.run_until(lambda r: r.result.state is State.IDLE)


def test_bus_down_latches_estop_keeps_running_and_needs_reset_after_it_is_back() -> None:
    source = StaticSource()
    wrapped: list[DownableBus] = []
    h = build_harness(source, wrap_bus=lambda bus: wrapped.append(DownableBus(bus)) or wrapped[0])  # type: ignore[func-returns-value]
    try:
        _healthy_and_reset(h, source)
        source.hand = POINT_N
        h.run_until(lambda r: r.result.state is State.EXECUTING)
        wrapped[0].down = True
        rec = h.run_until(lambda r: r.result.state is State.ESTOP, max_ticks=5)
        assert Fault.BUS_ERROR in rec.inputs.faults
        assert "bus_error" in rec.result.causes
        h.run_ticks(100)  # 2 s down: the loop keeps ticking, latched
        assert h.records[-1].result.state is State.ESTOP
        assert h.loop.drives.counters["tx_errors"] > 100
        for sim in h.sims:  # no frames reach them: they stop by themselves
            assert sim.velocity == 0.0
        wrapped[0].down = False
        source.hand = None
        h.run_ticks(150)  # back up: still latched until a reset
        assert h.records[-1].result.state is State.ESTOP
        assert Fault.BUS_ERROR not in h.records[-1].inputs.faults
        source.reset_next = True
        h.run_ticks(2)
        assert h.records[-1].result.state is State.IDLE
        assert not any(p.target_velocity for t, p in h.rpdos(h.cfg.can.left_node_id) if t >= rec.index)
    finally:
        h.close()


def _reset_frame(h, counter: int, pressed: bool = True, **kw: object) -> co.Frame:  # type: ignore[no-untyped-def]
    return h.codec.encode_reset(ResetFields(pressed, counter), **kw)


def _refused(h, frame: co.Frame) -> bool:  # type: ignore[no-untyped-def]
    h.send_panel(frame)
    h.run_ticks(2)
    return h.records[-1].result.state is State.ESTOP and not any(
        r.feedback.reset_requested for r in h.records[-2:]
    )


def test_forged_reset_requests_are_refused_and_a_genuine_one_accepted() -> None:
    h = build_harness(StaticSource())
    try:
        h.run_until(lambda r: not r.inputs.faults, max_ticks=50)
        assert h.records[-1].result.state is State.ESTOP  # booted latched
        assert _refused(h, _reset_frame(h, 1, frame_id=0x121))  # wrong id
        assert _refused(h, _reset_frame(h, 2, corrupt_crc=True))  # bad CRC
        assert _refused(h, co.Frame(h.codec.reset_id, b"\x01\x03"))  # wrong length
        # a genuine press resets ...
        h.send_panel(_reset_frame(h, 10))
        h.run_ticks(1)
        assert h.records[-1].feedback.reset_requested and h.records[-1].result.state is State.IDLE
        source = h.loop.source
        assert isinstance(source, StaticSource)
        source.hand = HandEvidence(Gesture.OPEN_PALM, 0.95)  # latch again
        h.run_until(lambda r: r.result.state is State.ESTOP)
        source.hand = None
        h.run_ticks(5)
        assert _refused(h, _reset_frame(h, 10))  # the same frame replayed: counter did not advance
        assert _refused(h, _reset_frame(h, 11))  # the button still held: no new rising edge
        assert _refused(h, _reset_frame(h, 5))  # counter going backwards
        refusals = h.loop.drives.reset_refusals
        assert "wrong_id" not in refusals  # frames on other ids are never taken for resets at all
        assert refusals["bad_crc"] == 1 and refusals["malformed"] == 1
        assert refusals["stale_counter"] == 2 and refusals["held"] == 1
        # release, then press: a new edge resets
        h.send_panel(_reset_frame(h, 12, pressed=False))
        h.send_panel(_reset_frame(h, 13))
        h.run_ticks(1)
        assert h.records[-1].result.state is State.IDLE
    finally:
        h.close()


def _is_valid_reset(h, arbitration_id: int, data: bytes) -> bool:  # type: ignore[no-untyped-def]
    return (
        arbitration_id == h.codec.reset_id
        and len(data) == 4
        and data[0] & 1 == 1
        and crc8_j1850(data[:-1]) == data[-1]
    )


def test_can_fuzz_causes_no_motion_no_crash_no_reset() -> None:
    source = StaticSource()
    source.hand = POINT_N  # everything a motion needs except a reset
    h = build_harness(source)
    rng = random.Random(20261212)
    sent = 0
    try:
        h.run_ticks(10)
        for _ in range(200):  # 4 s of bus time, 25 random frames per tick: 5000 frames
            for _ in range(25):
                arbitration_id = rng.randrange(0x800)
                data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
                if _is_valid_reset(h, arbitration_id, data):
                    continue
                h.send_panel(co.Frame(arbitration_id, data))
                sent += 1
            h.run_ticks(1)
        assert sent > 4900
        assert all(r.result.state is State.ESTOP for r in h.records)
        assert not any(r.feedback.reset_requested or r.inputs.reset_requested for r in h.records)
        assert not any(r.result.command.is_motion for r in h.records)
        for node in (h.cfg.can.left_node_id, h.cfg.can.right_node_id):
            assert all(
                p.target_velocity == 0 and p.controlword != Controlword.ENABLE_OPERATION
                for _, p in h.rpdos(node, own=True)
            )
        assert all(sim.velocity == 0.0 for sim in h.sims)
        assert h.loop.ticks == 210
    finally:
        h.close()


@pytest.mark.parametrize("rpdo_base", [0x200, 0x300, 0x400, 0x500])  # RPDO1..4 (CiA 301)
def test_a_foreign_command_to_our_drives_is_a_bus_error_in_the_tick_that_reads_it(rpdo_base: int) -> None:
    # our own RPDOs never come back to our socket: whatever arrives on them, another node sent
    h = build_harness(StaticSource())
    try:
        h.run_until(lambda r: not r.inputs.faults, max_ticks=50)  # booted latched, drives healthy
        forged = co.encode_rpdo1(1, co.Rpdo1(int(Controlword.ENABLE_OPERATION), 2000)).data
        for node in (h.cfg.can.left_node_id, h.cfg.can.right_node_id):
            h.send_panel(co.Frame(rpdo_base + node, forged))
            (rec,) = h.run_ticks(1)
            assert Fault.BUS_ERROR in rec.inputs.faults, f"0x{rpdo_base + node:03X} not flagged"
            assert f"0x{rpdo_base + node:03X}" in rec.feedback.fault_reasons[Fault.BUS_ERROR]
        h.send_panel(co.Frame(rpdo_base + 5, forged))  # a node that is not one of our drives
        (rec,) = h.run_ticks(1)
        assert Fault.BUS_ERROR not in rec.inputs.faults
        assert h.loop.drives.counters["foreign_own_id"] == 2
    finally:
        h.close()


@pytest.mark.parametrize(
    ("cob_id", "data", "reason"),
    [
        (0x77F, b"\x05", "another node sends on our id 0x77F"),  # our NMT heartbeat: the drives' dead-man
        (0x000, b"\x01\x00", "another node sends NMT commands (0x000 01 00)"),  # start all nodes
        (0x000, b"\x80\x01", "another node sends NMT commands (0x000 80 01)"),
    ],
)
def test_a_foreign_frame_on_our_nmt_heartbeat_or_nmt_id_is_a_bus_error(
    cob_id: int, data: bytes, reason: str
) -> None:
    # a second master (an old daemon still running) would keep the drives' consumer heartbeat fed
    h = build_harness(StaticSource())
    try:
        h.run_until(lambda r: not r.inputs.faults, max_ticks=50)
        h.send_panel(co.Frame(cob_id, data))
        (rec,) = h.run_ticks(1)
        assert Fault.BUS_ERROR in rec.inputs.faults and rec.result.state is State.ESTOP
        assert rec.feedback.fault_reasons[Fault.BUS_ERROR] == reason
        assert h.loop.drives.counters["foreign_own_id"] == 1
    finally:
        h.close()


def test_the_boot_process_nmt_commands_are_ours_not_a_bus_error() -> None:
    h = build_harness(StaticSource(), boot=True)  # boot: NMT pre-operational and start, on its own bus
    try:
        records = h.run_ticks(20)
        assert not any(Fault.BUS_ERROR in r.inputs.faults for r in records)
        assert h.loop.drives.counters["foreign_own_id"] == 0
        nmt = [f for f in h.frames if f.arbitration_id == 0x000]
        assert {f.data[0] for f in nmt} >= {0x80, 0x01}  # they were on the bus
    finally:
        h.close()


def test_a_foreign_command_while_moving_stops_the_robot_in_that_tick() -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        _healthy_and_reset(h, source)
        source.hand = POINT_N
        h.run_until(lambda r: r.result.state is State.EXECUTING)
        h.run_ticks(10)
        node = h.cfg.can.right_node_id
        h.send_panel(co.encode_rpdo1(node, co.Rpdo1(int(Controlword.ENABLE_OPERATION), 2000)))
        (rec,) = h.run_ticks(1)
        assert rec.result.state is State.ESTOP and "bus_error" in rec.result.causes
        sent = [p for t, p in h.rpdos(node, own=True) if t == rec.index]
        assert sent == [co.Rpdo1(int(Controlword.QUICK_STOP), 0)]  # quick stop in the same tick
    finally:
        h.close()


def test_a_forged_emcy_error_reset_neither_clears_a_fault_nor_lets_a_reset_through() -> None:
    # the EMCY error stands for a genuine one that left the statusword alone (an EMCY-only fault)
    h = build_harness(StaticSource())
    try:
        h.run_until(lambda r: not r.inputs.faults, max_ticks=50)  # booted latched, drives healthy
        node = h.cfg.can.left_node_id
        h.send_panel(co.encode_emcy(co.Emcy(node, 0x3210, 0x05)))  # DC link over-voltage
        (rec,) = h.run_ticks(1)
        assert Fault.DRIVE_FAULT in rec.inputs.faults
        h.send_panel(co.encode_emcy(co.Emcy(node, 0x0000, 0x00)))  # the forger's "error reset"
        h.send_panel(_reset_frame(h, 1))  # and a valid press right behind it
        for rec in h.run_ticks(5):
            assert Fault.DRIVE_FAULT in rec.inputs.faults
            assert rec.result.state is State.ESTOP
        assert any(r.feedback.reset_requested for r in h.records[-5:])  # the press itself was valid
        # the statusword's evidence clears it: the drive is not in fault after our fault reset
        cleared = h.run_until(lambda r: not r.inputs.faults, max_ticks=100)
        resets = [t for t, p in h.rpdos(node, own=True) if p.controlword == Controlword.FAULT_RESET]
        assert resets and resets[0] < cleared.index
        assert cleared.result.state is State.ESTOP  # and still latched until a new press
        h.send_panel(_reset_frame(h, 2, pressed=False))
        h.send_panel(_reset_frame(h, 3))
        (rec,) = h.run_ticks(1)
        assert rec.result.state is State.IDLE
    finally:
        h.close()
