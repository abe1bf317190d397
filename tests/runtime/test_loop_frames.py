"""The loop end to end on a real python-can bus, checked frame by frame from a recorder bus.

Real: the core, the CANopen edge, two simulated CiA 402 drives, python-can buses (``virtual``,
or ``GESTURE_SUPERVISOR_TEST_CAN=socketcan:vcan0``). Fake: only the clock (ticks are counted).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.accel_limit import max_wheel_step
from supervisor.actuation.cia402 import Controlword, DriveState
from supervisor.actuation.kinematics import BaseGeometry
from supervisor.actuation.supervisor_frames import Cause
from supervisor.vocabulary import Direction, Fault, Gesture, HandEvidence, State

from .harness import StaticSource, build_harness, runs

POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)
OPEN_PALM = HandEvidence(Gesture.OPEN_PALM, 0.95)

SCENARIO = """
rate_hz: 30
duration: 5.0
steps:
  - t: 0.0
    reset: true
  - t: 0.5
    hand: {gesture: pointing, direction: N, confidence: 0.95}
  - t: 3.0
    hand: null
"""


@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "drive_forward.yaml"
    path.write_text(SCENARIO)
    return path


def _reset_and_execute(h, source: StaticSource) -> None:  # type: ignore[no-untyped-def]
    h.run_until(lambda r: not (r.inputs.faults & {Fault.DRIVE_HEARTBEAT_LOST}))
    source.reset_next = True
    h.run_until(lambda r: r.result.state is State.IDLE)
    source.hand = POINT_N
    h.run_until(lambda r: r.result.state is State.EXECUTING)
    h.run_until(lambda r: all(s.state is DriveState.OPERATION_ENABLED and s.velocity > 0 for s in h.sims))


def test_scenario_drives_the_expected_controlword_and_velocity_sequence(scenario_file: Path) -> None:
    h = build_harness(scenario=scenario_file)
    try:
        assert h.loop.run(install_signal_handlers=False) == 0  # fake clock: the scenario, then the final stop
        h._drain(h.loop.ticks)
        geometry = BaseGeometry.from_config(h.cfg.can)
        left_v, right_v = geometry.wheel_velocities(0.3, 0.0)  # pointing N: 0.3 m/s in default.yaml
        for node, target in ((h.cfg.can.left_node_id, left_v), (h.cfg.can.right_node_id, right_v)):
            pdos = [p for _, p in h.rpdos(node)]
            assert all(p.mode == co.PROFILE_VELOCITY_MODE for p in pdos)
            assert runs([p.controlword for p in pdos]) == [
                Controlword.DISABLE_VOLTAGE,  # latched at boot, idle, confirming: unpowered
                Controlword.SHUTDOWN,  # executing: power up one confirmed step at a time
                Controlword.SWITCH_ON,
                Controlword.ENABLE_OPERATION,  # hand lost: a controlled stop, still enabled, ramps down ...
                Controlword.DISABLE_VOLTAGE,  # ... then disable at standstill
                Controlword.QUICK_STOP,  # the loop's final quick stop on exit
            ]
            # the velocity is never non-zero unless the controlword enables operation ...
            assert all(p.target_velocity == 0 for p in pdos if p.controlword != Controlword.ENABLE_OPERATION)
            # ... and while enabled it is 0 until the statusword confirms, then ramps to the twist's
            # wheel speed and back to 0, never by more than the acceleration limit per tick
            enabled = runs([p.target_velocity for p in pdos if p.controlword == Controlword.ENABLE_OPERATION])
            peak = enabled.index(target)
            assert enabled[0] == 0 and enabled[-1] == 0 and max(enabled) == target
            assert enabled[: peak + 1] == sorted(enabled[: peak + 1])
            assert enabled[peak:] == sorted(enabled[peak:], reverse=True)
            step = max_wheel_step(h.cfg.can.limits, h.cfg.can.track_width_m, geometry.counts_per_metre,
                                  h.loop.period_s)  # fmt: skip
            assert all(abs(b - a) <= step + 1 for a, b in itertools.pairwise(enabled))
        assert h.records[-1].result.state is State.IDLE
        assert all(s.state is DriveState.QUICK_STOP_ACTIVE or s.velocity == 0 for s in h.sims)
    finally:
        h.close()


def test_estop_frame_and_quick_stop_in_the_tick_that_decides_it() -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        _reset_and_execute(h, source)
        source.hand = OPEN_PALM
        decided = h.run_until(lambda r: r.result.state is State.ESTOP)
        h.run_ticks(2)
        estop_ticks = [t for t in h.ticks_of(h.codec.estop_id) if t >= decided.index]
        # the recorder is drained right after each tick's write: the frame belongs to that tick
        assert estop_ticks[0] - decided.index <= 1
        assert estop_ticks[0] == decided.index  # measured: the same tick
        decoded = h.codec.decode_estop(
            next(
                f.data for f in h.frames if f.tick == estop_ticks[0] and f.arbitration_id == h.codec.estop_id
            )
        )
        assert decoded is not None and decoded.crc_ok and decoded.fields.cause is Cause.ESTOP_GESTURE
        for node in (h.cfg.can.left_node_id, h.cfg.can.right_node_id):
            quick = [t for t, p in h.rpdos(node) if p.controlword == Controlword.QUICK_STOP]
            assert quick and quick[0] == decided.index
    finally:
        h.close()


def test_estop_repeated_while_latched() -> None:
    h = build_harness(StaticSource())
    try:
        h.run_ticks(50)  # 1 s latched at boot
        period_ticks = round(h.cfg.can.estop_repeat_period_s / h.loop.period_s)
        ticks = h.ticks_of(h.codec.estop_id)
        assert len(ticks) >= 50 // period_ticks
        assert max(b - a for a, b in itertools.pairwise(ticks)) <= period_ticks
    finally:
        h.close()


@pytest.mark.parametrize("silence", ["heartbeat", "everything"])
def test_drive_heartbeat_loss_stops_the_robot(silence: str) -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        _reset_and_execute(h, source)
        lost_at = h.records[-1].index
        if silence == "heartbeat":
            h.sims[0].inject.heartbeat_off = True
        else:
            h.sims[0].inject.silent = True
        rec = h.run_until(lambda r: r.result.state is State.ESTOP, max_ticks=100)
        assert Fault.DRIVE_HEARTBEAT_LOST in rec.inputs.faults
        assert "drive_heartbeat_lost" in rec.result.causes
        # our own timeout plus at most the drive's heartbeat period and one tick
        limit = (h.cfg.can.drive_heartbeat_timeout_s + h.sims[0].get(0x1017) / 1000.0) / h.loop.period_s + 1
        assert rec.index - lost_at <= limit
        h.run_ticks(30)
        assert all(p.target_velocity == 0 for t, p in h.rpdos(h.cfg.can.right_node_id) if t >= rec.index)
        assert h.sims[1].velocity == 0.0
    finally:
        h.close()


def test_drive_fault_stops_the_robot_and_stays_latched_after_the_fault_is_reset() -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        _reset_and_execute(h, source)
        h.sims[1].raise_fault()
        rec = h.run_until(lambda r: r.result.state is State.ESTOP, max_ticks=50)
        assert Fault.DRIVE_FAULT in rec.inputs.faults
        assert "drive_fault" in rec.result.causes
        h.run_ticks(150)  # 3 s: the edge resets the drive fault while latched ...
        assert h.sims[1].state is DriveState.SWITCH_ON_DISABLED
        assert 0x4210 in h.sims[1].emcy_sent and 0x0000 in h.sims[1].emcy_sent
        assert h.records[-1].result.state is State.ESTOP  # ... but only a reset clears the latch
        source.hand = None
        source.reset_next = True
        h.run_ticks(2)
        assert h.records[-1].result.state is State.IDLE
    finally:
        h.close()


def test_final_quick_stop_and_estop_when_the_loop_crashes() -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        _reset_and_execute(h, source)
        source.raise_on_poll = RuntimeError("boom")
        code = h.loop.run(install_signal_handlers=False)
        assert code == 1
        h._drain(10**9)
        last = [f for f in h.frames if f.tick == 10**9]
        estops = [h.codec.decode_estop(f.data) for f in last if f.arbitration_id == h.codec.estop_id]
        assert estops and estops[0] is not None and estops[0].fields.cause is Cause.INTERNAL_ERROR
        quick = {
            f.arbitration_id
            for f in last
            if (p := co.decode_rpdo1(f.data)) is not None
            and p.controlword == Controlword.QUICK_STOP
            and p.target_velocity == 0
        }
        assert quick == {
            co.pdo_cob_id(co.Pdo.RPDO1, n) for n in (h.cfg.can.left_node_id, h.cfg.can.right_node_id)
        }
    finally:
        h.close()


def test_drive_sims_stop_by_themselves_when_the_supervisor_goes_quiet() -> None:
    source = StaticSource()
    h = build_harness(source, boot=True)  # the boot configuration sets their consumer heartbeat
    try:
        _reset_and_execute(h, source)
        # the daemon dies (as after SIGKILL): only the drives keep running
        t0 = h.clock.t
        for k in range(1, 60):
            for sim in h.sims:
                sim.step(t0 + k * 0.01)
        for sim in h.sims:  # consumer heartbeat 250 ms, then 0x6007 = quick stop (0x605A = 6: stay)
            assert sim.state is DriveState.QUICK_STOP_ACTIVE
            assert sim.velocity == 0.0
            assert 0x8130 in sim.emcy_sent
    finally:
        h.close()
