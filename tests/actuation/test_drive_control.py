"""The per-drive controlword policy and fault conclusions, as timelines (scripted replies, no bus)."""

from __future__ import annotations

import pytest

from supervisor.actuation.canopen_frames import Emcy, NmtState, Tpdo1
from supervisor.actuation.cia402 import Controlword, DriveState, encode_statusword
from supervisor.actuation.drive_control import DriveController
from supervisor.config.can import CanConfig
from supervisor.vocabulary import Fault

CFG = CanConfig()
CW = Controlword


def _alive(d: DriveController, t: float, state: DriveState, velocity: int = 0, mode: int = 3) -> None:
    d.on_heartbeat(NmtState.OPERATIONAL, t)
    d.on_tpdo1(Tpdo1(encode_statusword(state), velocity, mode), t)


def test_nothing_heard_is_heartbeat_lost_and_nmt_start_is_sent_at_its_retry_rate() -> None:
    d = DriveController(1, CFG)
    assert d.faults(0.0) == {Fault.DRIVE_HEARTBEAT_LOST: "no heartbeat yet"}
    plans = [d.plan(want_motion=False, target_velocity=0, latched=True, now=k * 0.02) for k in range(50)]
    starts = [k for k, p in enumerate(plans) if p.nmt_start]
    assert starts == [0, 25]  # nmt_start_retry_s 0.5 at 50 Hz
    assert all(p.controlword is CW.DISABLE_VOLTAGE and p.target_velocity == 0 for p in plans)


def test_power_up_one_confirmed_step_per_tick_and_velocity_only_when_enabled() -> None:
    d = DriveController(1, CFG)
    state, t, sent = DriveState.SWITCH_ON_DISABLED, 0.0, []
    replies = {CW.SHUTDOWN: DriveState.READY_TO_SWITCH_ON, CW.SWITCH_ON: DriveState.SWITCHED_ON,
               CW.ENABLE_OPERATION: DriveState.OPERATION_ENABLED}  # fmt: skip
    for _ in range(5):
        _alive(d, t, state)
        plan = d.plan(want_motion=True, target_velocity=1000, latched=False, now=t)
        sent.append((plan.controlword, plan.target_velocity))
        state = replies.get(plan.controlword, state)
        t += 0.02
    assert sent == [(CW.SHUTDOWN, 0), (CW.SWITCH_ON, 0), (CW.ENABLE_OPERATION, 0),
                    (CW.ENABLE_OPERATION, 1000), (CW.ENABLE_OPERATION, 1000)]  # fmt: skip
    assert d.faults(t) == {}


def test_enable_timeout_is_a_drive_fault() -> None:
    d = DriveController(1, CFG)
    t = 0.0
    while t < CFG.enable_timeout_s + 0.1:
        _alive(d, t, DriveState.SWITCH_ON_DISABLED)  # the drive ignores every command
        d.plan(want_motion=True, target_velocity=1000, latched=False, now=t)
        t += 0.02
    assert Fault.DRIVE_FAULT in d.faults(t)


def test_latched_quick_stop_then_disable_at_standstill() -> None:
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.OPERATION_ENABLED, velocity=20000)
    assert d.plan(want_motion=False, target_velocity=0, latched=True, now=0.0).controlword is CW.QUICK_STOP
    _alive(d, 0.02, DriveState.QUICK_STOP_ACTIVE, velocity=10000)
    assert d.plan(want_motion=False, target_velocity=0, latched=True, now=0.02).controlword is CW.QUICK_STOP
    _alive(d, 0.04, DriveState.QUICK_STOP_ACTIVE, velocity=CFG.standstill_counts_per_s)
    assert (
        d.plan(want_motion=False, target_velocity=0, latched=True, now=0.04).controlword
        is CW.DISABLE_VOLTAGE
    )
    _alive(d, 0.06, DriveState.SWITCH_ON_DISABLED)
    assert (
        d.plan(want_motion=False, target_velocity=0, latched=True, now=0.06).controlword
        is CW.DISABLE_VOLTAGE
    )
    assert d.faults(0.06) == {}


def test_controlled_stop_stays_enabled_on_the_ramp_then_disables_at_standstill() -> None:
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.OPERATION_ENABLED, velocity=20000)
    plan = d.plan(want_motion=False, target_velocity=15000, latched=False, now=0.0, ramping=True)
    assert (plan.controlword, plan.target_velocity) == (CW.ENABLE_OPERATION, 15000)  # the limiter's ramp
    _alive(d, 0.02, DriveState.OPERATION_ENABLED, velocity=5000)
    plan = d.plan(want_motion=False, target_velocity=0, latched=False, now=0.02, ramping=False)
    assert (plan.controlword, plan.target_velocity) == (CW.ENABLE_OPERATION, 0)  # the drive's 0x6084 ramp
    _alive(d, 0.04, DriveState.OPERATION_ENABLED, velocity=CFG.standstill_counts_per_s)
    plan = d.plan(want_motion=False, target_velocity=0, latched=False, now=0.04)
    assert plan.controlword is CW.DISABLE_VOLTAGE
    _alive(d, 0.06, DriveState.OPERATION_ENABLED, velocity=10000)  # an e-stop during the ramp: quick stop
    assert d.plan(want_motion=False, target_velocity=0, latched=True, now=0.06).controlword is CW.QUICK_STOP
    assert d.faults(0.06) == {}


def test_controlled_stop_that_never_reaches_standstill_is_a_drive_fault() -> None:
    d = DriveController(1, CFG)
    t = 0.0
    while t < CFG.stop_timeout_s + 0.1:
        _alive(d, t, DriveState.OPERATION_ENABLED, velocity=20000)
        d.plan(want_motion=False, target_velocity=0, latched=False, now=t)
        t += 0.02
    assert "controlled stop" in d.faults(t - 0.02)[Fault.DRIVE_FAULT]


def test_unconfirmed_quick_stop_is_a_drive_fault_after_its_timeout() -> None:
    d = DriveController(1, CFG)
    t = 0.0
    faults_at = None
    while t < 0.5 and faults_at is None:
        _alive(d, t, DriveState.OPERATION_ENABLED, velocity=20000)  # never confirms
        d.plan(want_motion=False, target_velocity=0, latched=True, now=t)
        if Fault.DRIVE_FAULT in d.faults(t):
            faults_at = t
        t += 0.02
    assert faults_at is not None
    assert CFG.quick_stop_confirm_timeout_s < faults_at <= CFG.quick_stop_confirm_timeout_s + 0.04
    assert "quick stop not confirmed" in d.faults(t)[Fault.DRIVE_FAULT]


def test_stale_heartbeat_nmt_state_and_statusword_are_heartbeat_lost() -> None:
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.SWITCH_ON_DISABLED)
    assert d.faults(0.1) == {}
    assert Fault.DRIVE_HEARTBEAT_LOST in d.faults(CFG.drive_heartbeat_timeout_s + 0.01)
    d.on_heartbeat(NmtState.PRE_OPERATIONAL, 1.0)
    assert "NMT state PRE_OPERATIONAL" in d.faults(1.0)[Fault.DRIVE_HEARTBEAT_LOST]
    d.on_heartbeat(NmtState.OPERATIONAL, 1.0)
    assert "statusword stale" in d.faults(1.0)[Fault.DRIVE_HEARTBEAT_LOST]


def test_fault_bit_emcy_undefined_statusword_and_wrong_mode_are_drive_faults() -> None:
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.FAULT)
    assert "statusword fault" in d.faults(0.0)[Fault.DRIVE_FAULT]
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.SWITCH_ON_DISABLED)
    d.on_emcy(Emcy(1, 0x2310, 1))
    assert "EMCY 0x2310" in d.faults(0.0)[Fault.DRIVE_FAULT]
    d = DriveController(1, CFG)
    d.on_heartbeat(NmtState.OPERATIONAL, 0.0)
    d.on_tpdo1(Tpdo1(0x0001, 0), 0.0)  # ready bit without switch-on-disabled: no CiA 402 state
    assert "undefined statusword 0x0001" in d.faults(0.0)[Fault.DRIVE_FAULT]
    _alive(d, 0.0, DriveState.OPERATION_ENABLED, mode=1)
    assert "mode of operation 1" in d.faults(0.0)[Fault.DRIVE_FAULT]


def test_fault_reset_only_while_latched_as_an_edge_at_its_retry_rate() -> None:
    d = DriveController(1, CFG)
    sent = []
    for k in range(150):  # 3 s; the drive is faulted from t=0, the core latches at t=0.2
        t = k * 0.02
        _alive(d, t, DriveState.FAULT)
        sent.append(d.plan(want_motion=False, target_velocity=0, latched=k >= 10, now=t).controlword)
    resets = [k for k, cw in enumerate(sent) if cw is CW.FAULT_RESET]
    # first after the fault stood for fault_reset_retry_s (1 s), so it is seen; then every 1 s
    assert resets == [50, 100]
    assert all(sent[k + 1] is CW.DISABLE_VOLTAGE for k in resets)  # bit 7 falls again: next is an edge
    d2 = DriveController(1, CFG)
    for k in range(60):  # wanting motion never resets a fault
        _alive(d2, k * 0.02, DriveState.FAULT)
        assert d2.plan(
            want_motion=True, target_velocity=500, latched=False, now=k * 0.02
        ).controlword is not (CW.FAULT_RESET)


def test_a_fault_that_appears_while_latched_is_reported_for_a_retry_period_before_its_reset() -> None:
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.SWITCH_ON_DISABLED)
    d.plan(want_motion=False, target_velocity=0, latched=True, now=0.0)
    sent = []
    for k in range(1, 60):
        t = 2.0 + k * 0.02  # faulted from t=2.02 on, long after the last fault reset
        _alive(d, t, DriveState.FAULT)
        assert Fault.DRIVE_FAULT in d.faults(t)
        sent.append((t, d.plan(want_motion=False, target_velocity=0, latched=True, now=t).controlword))
    first_reset = next(t for t, cw in sent if cw is CW.FAULT_RESET)
    assert first_reset - 2.02 >= CFG.fault_reset_retry_s - 1e-6


def test_motion_wanted_again_during_a_quick_stop_finishes_the_stop_first() -> None:
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.QUICK_STOP_ACTIVE, velocity=15000)
    assert d.plan(want_motion=True, target_velocity=9000, latched=False, now=0.0).controlword is CW.QUICK_STOP
    _alive(d, 0.02, DriveState.QUICK_STOP_ACTIVE, velocity=0)
    plan = d.plan(want_motion=True, target_velocity=9000, latched=False, now=0.02)
    assert (plan.controlword, plan.target_velocity) == (CW.DISABLE_VOLTAGE, 0)  # then power up again
    _alive(d, 0.04, DriveState.SWITCH_ON_DISABLED)
    assert d.plan(want_motion=True, target_velocity=9000, latched=False, now=0.04).controlword is CW.SHUTDOWN


def _flicker_while_stopping(d: DriveController, seconds: float, tpdos_per_tick: int) -> list[float]:
    """The drive alternates 'operation enabled' / 'switch on disabled' while being stopped.

    ``tpdos_per_tick`` 1: one statusword a tick, alternating; 2: both within every tick (the tick
    itself only ever sees 'switch on disabled'). Returns the times drive_fault was active.
    """
    faulted, t, k = [], 0.0, 0
    while t < seconds:
        states = (
            [DriveState.OPERATION_ENABLED, DriveState.SWITCH_ON_DISABLED]
            if tpdos_per_tick == 2
            else [DriveState.OPERATION_ENABLED if k % 2 == 0 else DriveState.SWITCH_ON_DISABLED]
        )
        for state in states:
            _alive(d, t, state)
        if Fault.DRIVE_FAULT in d.faults(t):
            faulted.append(t)
        d.plan(want_motion=False, target_velocity=0, latched=True, now=t)
        t, k = t + 0.02, k + 1
    return faulted


@pytest.mark.parametrize("tpdos_per_tick", [1, 2])
def test_a_statusword_flickering_between_enabled_and_disabled_is_a_drive_fault(tpdos_per_tick: int) -> None:
    d = DriveController(1, CFG)
    faulted = _flicker_while_stopping(d, 3.0, tpdos_per_tick)
    assert faulted, "a drive that keeps re-enabling itself while stopped raised no drive_fault"
    # judged over the stop window: raised soon after the confirm timeout and held while it flickers
    assert faulted[0] <= CFG.quick_stop_confirm_timeout_s + 0.1
    assert faulted == pytest.approx([k * 0.02 for k in range(round(faulted[0] / 0.02), 150)])
    assert "quick stop not confirmed" in d.faults(3.0)[Fault.DRIVE_FAULT]
    # once it stays disabled for drive_feedback_timeout_s the fault clears (an operator may reset)
    t = 3.0
    while t < 3.0 + CFG.drive_feedback_timeout_s + 0.1:
        _alive(d, t, DriveState.SWITCH_ON_DISABLED)
        d.plan(want_motion=False, target_velocity=0, latched=True, now=t)
        t += 0.02
    assert d.faults(t) == {}


def test_a_drive_that_leaves_operation_enabled_by_itself_while_driving_is_a_drive_fault() -> None:
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.OPERATION_ENABLED)
    assert d.plan(want_motion=True, target_velocity=1000, latched=False, now=0.0).target_velocity == 1000
    # one statusword of 'switch on disabled' between two of 'operation enabled', within one tick
    _alive(d, 0.02, DriveState.SWITCH_ON_DISABLED)
    _alive(d, 0.02, DriveState.OPERATION_ENABLED)
    assert "left operation enabled" in d.faults(0.02)[Fault.DRIVE_FAULT]


def test_an_emcy_error_reset_alone_never_clears_a_fault() -> None:
    # a forged EMCY 0x0000 (or a drive's own, sent before its statusword agrees) is no evidence
    d = DriveController(1, CFG)
    _alive(d, 0.0, DriveState.SWITCH_ON_DISABLED)
    d.on_emcy(Emcy(1, 0x8130, 1))
    d.on_emcy(Emcy(1, 0x0000, 0))
    assert "EMCY 0x8130" in d.faults(0.0)[Fault.DRIVE_FAULT]
    t = 0.0
    while True:  # latched: the fault reset comes after fault_reset_retry_s, as for any fault
        _alive(d, t, DriveState.SWITCH_ON_DISABLED)
        assert Fault.DRIVE_FAULT in d.faults(t), f"cleared at {t} before any fault reset"
        if d.plan(want_motion=False, target_velocity=0, latched=True, now=t).controlword is CW.FAULT_RESET:
            break
        t += 0.02
    assert t >= CFG.fault_reset_retry_s - 1e-6
    t += 0.02
    _alive(d, t, DriveState.SWITCH_ON_DISABLED)  # the statusword after the fault reset: the evidence
    assert d.faults(t) == {}
    # a drive in fault stays faulted whatever EMCY says, until its statusword leaves fault
    _alive(d, t, DriveState.FAULT)
    d.on_emcy(Emcy(1, 0x0000, 0))
    assert "statusword fault" in d.faults(t)[Fault.DRIVE_FAULT]
