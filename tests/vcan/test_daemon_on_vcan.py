"""The daemon, two simulated drives and a bus recorder as separate processes on a real vcan0.

Processes: ``gesture-supervisor run`` (the daemon, scenario source), two ``hil.drive_sim``
drives (nodes 1 and 2), and the recorder (a python-can socket in this test process that also
plays the operator panel and the fuzzer). Everything is checked from the recorded frames,
decoded with the project's codecs (``config/supervisor.dbc``, the fixed PDO mapping).

No timing assertions beyond "within 10x the configured timeout": inside the TCG VM Python runs
about 15x slower than on the host (see hil/README.md). The rig's timeouts are loosened to match.
"""

from __future__ import annotations

import random
import signal
import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import TYPE_CHECKING, Any, TypeVar

import can
import pytest
from vcan_support import (
    DRIVE_TIMEOUT_S,
    STATE_TIMEOUT_S,
    Rig,
    Stamped,
    set_link,
    wait_until,
)

if TYPE_CHECKING:
    from supervisor.actuation.supervisor_frames import HeartbeatFields

V = TypeVar("V")
pytestmark = [pytest.mark.vcan, pytest.mark.slow]

Step = dict[str, object]
NO_HAND: Step = {"hand": None}
POINT_N: Step = {"hand": {"gesture": "pointing", "direction": "N", "confidence": 0.95}}
OPEN_PALM: Step = {"hand": {"gesture": "open_palm", "confidence": 0.95}}
# a scripted operator reset; the second pulse only matters if a late tick in the VM missed the first
RESET: list[Step] = [{"t": 0.0, **NO_HAND}, {"t": 1.0, "reset": True}, {"t": 2.0, "reset": True}]
LONG = 600.0  # scenario duration for tests that end the daemon themselves


def _runs(values: Sequence[V]) -> list[V]:
    """Consecutive duplicates collapsed: [a, a, b, a] -> [a, b, a]."""
    out: list[V] = []
    for value in values:
        if not out or out[-1] != value:
            out.append(value)
    return out


def _is_subsequence(needle: Sequence[object], hay: Sequence[object]) -> bool:
    it = iter(hay)
    return all(any(x == y for y in it) for x in needle)


def _states(beats: Sequence[Stamped[HeartbeatFields]]) -> list[str]:
    return [str(b.value.state) for b in beats]


# --------------------------------------------------------------------------------------------


def test_scenario_drives_the_expected_frame_sequence(rig: Rig) -> None:
    from supervisor.actuation.cia402 import Controlword, DriveState
    from supervisor.actuation.kinematics import BaseGeometry
    from supervisor.actuation.supervisor_frames import Cause

    rig.start_drives()
    scenario = rig.write_scenario(
        [
            *RESET,
            {"t": 3.0, **POINT_N},  # held 1 s -> executing, forward at 0.3 m/s (default map)
            {"t": 7.0, **NO_HAND},  # hand lost -> controlled stop back to idle
            {"t": 11.0, **OPEN_PALM},  # -> e-stop, latched (4 s after: the controlled stop has ended,
            {"t": 11.6, **NO_HAND},  # even when a loaded VM stalls the loop on the way)
        ],
        duration=13.0,
    )
    daemon = rig.start_daemon(scenario)
    latched = rig.wait_heartbeat(
        lambda h: h.state == "estop" and h.cause == Cause.ESTOP_GESTURE, "e-stop from the open palm"
    )
    if daemon.alive:  # a finite scenario may end the daemon by itself; else end it as systemd would
        time.sleep(1.0)
        daemon.signal(signal.SIGTERM)
    assert daemon.wait(60) == 0, daemon.tail()

    # the supervisor's view: boot latched, reset to idle, confirm, execute, stop, e-stop
    beats = rig.heartbeats()
    assert beats[0].value.state == "estop" and beats[0].value.latched  # boots latched
    states = _runs(_states(beats))
    assert _is_subsequence(["estop", "idle", "confirming", "executing", "idle", "estop"], states), states
    assert "executing" not in states[states.index("executing") + 1 :], states

    forward = BaseGeometry.from_config(rig.can_cfg).wheel_velocities(0.3, 0.0)
    estop_frames = rig.estops(since=latched.t - 5.0)
    assert estop_frames, "no EStop frame after the open palm"
    first_estop_t = min(
        f.t for f in rig.estops() if f.t > beats[0].t + 1.0 and f.value.cause == Cause.ESTOP_GESTURE
    )
    for index, node in enumerate(rig.nodes):
        rpdos = rig.rpdos(node)
        words = [r.value.controlword for r in rpdos]
        # frame by frame, repeats collapsed: disabled while latched and idle, the power-up
        # sequence only when motion is allowed, the controlled stop (still enabled, ramping down)
        # then disable, disabled while latched, and on SIGTERM the shutdown quick stop
        expected = [
            Controlword.DISABLE_VOLTAGE,
            Controlword.SHUTDOWN,
            Controlword.SWITCH_ON,
            Controlword.ENABLE_OPERATION,
            Controlword.DISABLE_VOLTAGE,
        ]
        got = _runs(words)
        assert got in (expected, [*expected, Controlword.QUICK_STOP]), f"node {node}: {[hex(w) for w in got]}"
        moving = [r for r in rpdos if r.value.target_velocity != 0]
        assert moving, f"node {node}: no target velocity was ever sent"
        assert {r.value.controlword for r in moving} == {Controlword.ENABLE_OPERATION}
        speeds = [r.value.target_velocity for r in moving]  # ramped up to the twist's speed and down
        assert max(speeds, key=abs) == forward[index], f"node {node}"
        assert all(r.t < first_estop_t for r in moving), "motion after the e-stop"
        # the drive confirmed: enabled before it got a velocity, then disabled (no quick stop)
        tpdo_states = _runs([s.value[0] for s in rig.tpdo1s(node)])
        assert _is_subsequence(
            [DriveState.SWITCH_ON_DISABLED, DriveState.OPERATION_ENABLED, DriveState.SWITCH_ON_DISABLED],
            tpdo_states,
        ), f"node {node}: {tpdo_states}"
        after_enabled = tpdo_states[tpdo_states.index(DriveState.OPERATION_ENABLED) + 1]
        assert after_enabled == DriveState.SWITCH_ON_DISABLED, f"node {node}: {tpdo_states}"
        first_enabled_t = next(s.t for s in rig.tpdo1s(node) if s.value[0] == DriveState.OPERATION_ENABLED)
        assert moving[0].t > first_enabled_t, "velocity sent before the drive reported operation enabled"
    # motion only while the supervisor said so; after it, only the controlled stop's ramp down
    cruise_end = max(r.t for r in moving if r.value.target_velocity == forward[-1])
    during = [b for b in beats if moving[0].t <= b.t <= cruise_end]
    assert during and all(b.value.state == "executing" and b.value.motion_allowed for b in during)
    ramp_down = [abs(r.value.target_velocity) for r in moving if r.t > cruise_end]
    assert ramp_down == sorted(ramp_down, reverse=True), ramp_down
    assert all(b.value.state != "estop" for b in beats if cruise_end < b.t <= moving[-1].t)


def test_sigkill_of_the_daemon_stops_both_drives_by_themselves(rig: Rig) -> None:
    from supervisor.actuation.cia402 import DriveState

    drives = rig.start_drives()
    daemon = rig.start_daemon(rig.write_scenario([*RESET, {"t": 3.0, **POINT_N}], LONG))

    def moving_now(node: int) -> bool:  # its newest frame, not any frame so far
        newest = rig.tpdo1s(node)[-1:]
        return bool(newest) and newest[0].value[0] == DriveState.OPERATION_ENABLED and (
            newest[0].value[1].velocity_actual > 0
        )

    wait_until(lambda: all(moving_now(n) for n in rig.nodes), 2 * STATE_TIMEOUT_S, "both drives moving")
    killed_at = time.time()
    daemon.signal(signal.SIGKILL)
    assert daemon.wait(30) == -signal.SIGKILL

    def stopped(node: int) -> object:
        after = rig.tpdo1s(node, since=killed_at)
        return next(  # consumer heartbeat lost: 0x6007 = quick stop, 0x605A = 6 stays there
            (
                s
                for s in after
                if s.value[0] == DriveState.QUICK_STOP_ACTIVE and s.value[1].velocity_actual == 0
            ),
            None,
        )

    for node in rig.nodes:
        wait_until(
            partial(stopped, node),
            10 * DRIVE_TIMEOUT_S + STATE_TIMEOUT_S,
            f"drive {node} stopped by its consumer heartbeat",
        )
        after = rig.tpdo1s(node, since=killed_at)
        left_enabled = next(s for s in after if s.value[0] != DriveState.OPERATION_ENABLED)
        # a quick stop of its own, within 10x its consumer heartbeat time (TCG VM)
        assert left_enabled.value[0] == DriveState.QUICK_STOP_ACTIVE
        assert left_enabled.t - killed_at < 10 * DRIVE_TIMEOUT_S
        assert drives[node].alive, drives[node].tail()
    assert not rig.rpdos(rig.nodes[0], since=killed_at + 0.5), "someone still commands the drive"


@pytest.mark.parametrize(
    ("signum", "cause_name", "fault_name"),
    [
        (signal.SIGUSR2, "DRIVE_HEARTBEAT_LOST", "drive_heartbeat_lost"),  # the drive stops its heartbeat
        (signal.SIGUSR1, "DRIVE_FAULT", "drive_fault"),  # the drive raises a fault (EMCY + fault bit)
    ],
    ids=["heartbeat_lost", "drive_fault"],
)
def test_a_failing_drive_latches_estop_while_moving(
    rig: Rig, signum: int, cause_name: str, fault_name: str
) -> None:
    from supervisor.actuation.supervisor_frames import Cause
    from supervisor.vocabulary import Fault

    drives = rig.start_drives()
    daemon = rig.start_daemon(rig.write_scenario([*RESET, {"t": 3.0, **POINT_N}], LONG))
    rig.wait_heartbeat(lambda h: h.state == "executing" and h.motion_allowed, "executing")
    wait_until(
        lambda: any(r.value.target_velocity != 0 for r in rig.rpdos(rig.nodes[0])), STATE_TIMEOUT_S, "motion"
    )
    failing = rig.nodes[1]
    injected_at = time.time()
    drives[failing].signal(signum)
    beat = rig.wait_heartbeat(
        lambda h: h.state == "estop", "e-stop after the drive failed", since=injected_at
    )
    assert beat.value.latched and not beat.value.motion_allowed
    assert beat.value.cause == Cause[cause_name], beat.value
    assert Fault(fault_name) in beat.value.faults, beat.value
    estops = [e for e in rig.estops(since=injected_at) if e.value.cause == Cause[cause_name]]
    assert estops, "no EStop frame with the cause"
    # from the tick that decided the e-stop on (its EStop frame goes first), no motion to any drive
    for node in rig.nodes:
        assert all(r.value.target_velocity == 0 for r in rig.rpdos(node, since=estops[0].t)), f"node {node}"
    if fault_name == "drive_fault":
        emcy = rig.recorder.frames([0x080 + failing], since=injected_at)
        assert emcy and bytes(emcy[0].data[:2]) != b"\x00\x00", "no EMCY with an error code"
    later = rig.heartbeats_through(beat.t, beat.t + 2.0, "2 s after the e-stop")
    assert all(b.value.state == "estop" and b.value.latched for b in later), _runs(_states(later))
    assert daemon.alive, daemon.tail()


def test_link_down_latches_bus_error_and_stays_latched_after_link_up(rig: Rig) -> None:

    rig.start_drives()
    daemon = rig.start_daemon(rig.write_scenario(RESET, LONG))
    idle = rig.wait_heartbeat(lambda h: h.state == "idle", "idle after the scripted reset")
    # past the scenario's second reset pulse, which would clear a latch by itself
    settled = rig.heartbeats_through(idle.t, idle.t + 2.0, "2 s of idle")
    assert all(b.value.state == "idle" for b in settled), _runs(_states(settled))

    try:
        set_link(rig.target.channel, up=False)
    except PermissionError:
        pytest.skip("setting the link down needs CAP_NET_ADMIN (root; the VM runs the suite as root)")
    try:
        time.sleep(3.0)  # an outage of 3 s: the daemon must notice it and stay latched
        # the daemon keeps running, latched, and says why on its control socket (no bus needed)
        status = wait_until(
            lambda: _status_while(
                rig, lambda st: st.get("state") == "estop" and "bus_error" in st.get("faults", [])
            ),
            STATE_TIMEOUT_S,
            "status: estop with bus_error while the link is down",
        )
        assert daemon.alive, daemon.tail()
    finally:
        set_link(rig.target.channel, up=True)
    assert "bus_error" in str(status)
    assert "fault bus_error" in daemon.log(), daemon.tail()
    up_at = time.time()
    first = rig.wait_heartbeat(lambda h: True, "heartbeats again after link up", since=up_at)
    assert first.value.state == "estop" and first.value.latched
    # the bus is fine again, drives recover (fault reset while latched): still latched
    later = rig.heartbeats_through(up_at, up_at + 5.0, "5 s after link up")
    assert daemon.alive, daemon.tail()
    assert all(b.value.state == "estop" and b.value.latched for b in later), _states(later)
    # ... until the operator resets, once nothing is faulty any more
    rig.wait_heartbeat(lambda h: not h.faults, "no active faults after link up", since=up_at)
    pressed_at = time.time()
    rig.press_reset()
    rig.wait_heartbeat(
        lambda h: h.state == "idle" and not h.latched, "idle after the reset", since=pressed_at
    )


def _status_while(rig: Rig, predicate: Callable[[dict[str, Any]], bool]) -> dict[str, Any] | None:
    """The daemon's status over its control socket if ``predicate`` holds for it, else None."""
    from supervisor.daemon.control_socket import request
    from supervisor.errors import ControlSocketError

    try:
        status = request(rig.work / "control.sock", {"cmd": "status"})
    except ControlSocketError:
        return None
    return status if predicate(status) else None


# ids the drives listen to (NMT, SYNC, their RPDOs and SDO requests): a forged command addressed to
# a drive is the drive's problem, not the supervisor's; leaving them out also means every RPDO on
# the bus is the daemon's.
def _drive_inbound_ids(nodes: Sequence[int]) -> set[int]:
    ids = {0x000, 0x080}
    for node in nodes:
        ids |= {base + node for base in (0x200, 0x300, 0x400, 0x500, 0x600)}
    return ids


def _fuzz_frames(rig: Rig, count: int, seed: int) -> list[can.Message]:
    rng = random.Random(seed)
    excluded = _drive_inbound_ids(rig.nodes)
    frames: list[can.Message] = []
    while len(frames) < count:
        extended = rng.random() < 0.1
        arbitration_id = rng.getrandbits(29 if extended else 11)
        if not extended and arbitration_id in excluded:
            continue
        data = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 8)))
        if not extended and arbitration_id == rig.codec.reset_id:
            checked = rig.codec.decode_reset(data)
            if checked is not None and checked.crc_ok:
                continue  # a valid ResetRequest is not fuzz
        remote = rng.random() < 0.03
        frames.append(
            can.Message(
                arbitration_id=arbitration_id,
                is_extended_id=extended,
                is_remote_frame=remote,
                data=b"" if remote else data,
                dlc=len(data),
            )
        )
    # a share aimed at what the daemon reads: panel, heartbeats, TPDOs, EMCY of both drives
    targets = [rig.codec.reset_id] + [base + n for n in rig.nodes for base in (0x080, 0x180, 0x280, 0x700)]
    for i in range(0, count, 4):
        arbitration_id = rng.choice(targets)
        data = bytes(rng.getrandbits(8) for _ in range(rng.choice((1, 4, 7, 8))))
        checked = rig.codec.decode_reset(data) if arbitration_id == rig.codec.reset_id else None
        if checked is None or not checked.crc_ok:
            frames[i] = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
    return frames


def test_can_fuzz_causes_no_motion_no_crash_no_reset(rig: Rig) -> None:
    from supervisor.actuation.cia402 import Controlword, DriveState

    rig.start_drives()
    daemon = rig.start_daemon(rig.write_scenario([{"t": 0.0, **NO_HAND}], LONG))  # boots latched
    start = time.time()
    for msg in _fuzz_frames(rig, 3000, seed=20261212):
        rig.recorder.send_message(msg)  # from the recorder's socket: fuzz is not in the recording
    fuzz_end = time.time()
    rig.wait_heartbeat(lambda h: True, "a heartbeat after the fuzz", since=fuzz_end + 1.0)
    assert daemon.alive, daemon.tail()
    assert "Traceback" not in daemon.log(), daemon.tail()
    assert "reset request refused" in daemon.log(), "the fuzz never reached the daemon's panel filter"
    beats = rig.heartbeats(since=start)
    assert all(b.value.state == "estop" and b.value.latched and not b.value.motion_allowed for b in beats)
    for node in rig.nodes:
        rpdos = rig.rpdos(node)
        assert rpdos, f"no RPDO to node {node}"
        assert all(r.value.target_velocity == 0 for r in rpdos)
        assert all(r.value.controlword != Controlword.ENABLE_OPERATION for r in rpdos)
        assert all(s.value[0] != DriveState.OPERATION_ENABLED for s in rig.tpdo1s(node))
    # not stuck either: once the garbage is gone, a real reset is accepted
    rig.wait_heartbeat(lambda h: not h.faults, "no active faults after the fuzz", since=fuzz_end)
    pressed_at = time.time()
    rig.press_reset()
    rig.wait_heartbeat(lambda h: h.state == "idle", "idle after a valid reset", since=pressed_at)


def _still_latched(rig: Rig, seconds: float, what: str) -> None:
    since = time.time()
    beats = rig.heartbeats_through(since, since + seconds, what)
    assert all(b.value.state == "estop" and b.value.latched for b in beats), f"{what}: {_states(beats)}"


def test_forged_reset_requests_are_refused(rig: Rig) -> None:
    from supervisor.actuation.supervisor_frames import Cause

    drives = rig.start_drives()
    daemon = rig.start_daemon(
        rig.write_scenario([{"t": 0.0, **NO_HAND}], LONG),
        config_extra={"can": {"reset_release_timeout_s": 3.0}},
    )
    rig.wait_heartbeat(lambda h: h.state == "estop" and not h.faults, "latched at boot, drives healthy")

    # wrong id: a perfect press on the neighbouring id and on the highest id
    for frame_id in (rig.codec.reset_id + 1, 0x7FF):
        for pressed in (False, True, False):
            rig.send_reset(pressed, frame_id=frame_id)
    _still_latched(rig, 2.0, "wrong id")
    # bad CRC
    for pressed in (False, True, False):
        rig.send_reset(pressed, corrupt_crc=True)
    _still_latched(rig, 2.0, "bad CRC")
    # repeated counter: released with counter c, then "pressed" again with counter c
    counter = rig.send_reset(False)
    rig.send_reset(True, counter=counter)
    _still_latched(rig, 2.0, "repeated counter")
    assert "stale_counter" in daemon.log() and "bad_crc" in daemon.log(), daemon.tail()

    # the same rig does accept a real press (so the refusals above mean something) ...
    rig.press_reset()
    rig.wait_heartbeat(lambda h: h.state == "idle", "idle after a valid press")
    # ... and a held button resets once: press and keep holding while an e-stop comes
    rig.send_reset(True)
    time.sleep(0.2)
    frozen = drives[rig.nodes[1]]
    frozen.signal(signal.SIGSTOP)  # the right drive goes silent -> drive_heartbeat_lost
    try:
        lost_at = time.time()
        deadline = lost_at + STATE_TIMEOUT_S
        while not any(b.value.state == "estop" for b in rig.heartbeats(since=lost_at)):
            rig.send_reset(True)  # held
            assert time.time() < deadline, "no e-stop after the drive went silent"
            time.sleep(0.1)
    finally:
        frozen.signal(signal.SIGCONT)
    latched = next(b for b in rig.heartbeats(since=lost_at) if b.value.state == "estop")
    assert latched.value.cause in (Cause.DRIVE_HEARTBEAT_LOST, Cause.DRIVE_FAULT), latched.value
    held_since = time.time()
    while time.time() < held_since + 5.0:  # still held, the drive is back: must stay latched
        rig.send_reset(True)
        time.sleep(0.1)
    after = rig.heartbeats(since=latched.t)
    assert all(b.value.state == "estop" for b in after), f"a held button reset: {_runs(_states(after))}"
    rig.send_reset(False)
    rig.wait_heartbeat(lambda h: not h.faults, "drive healthy again", since=held_since)
    pressed_at = time.time()
    rig.press_reset()
    rig.wait_heartbeat(
        lambda h: h.state == "idle", "idle after releasing and pressing again", since=pressed_at
    )


def _forge_drive_commands(rig: Rig, node: int, seconds: float) -> float:
    """Another node's power-up sequence plus a velocity on ``node``'s RPDO1; returns its start."""
    from supervisor.actuation import canopen_frames as co
    from supervisor.actuation.cia402 import Controlword

    start = time.time()
    words = (Controlword.SHUTDOWN, Controlword.SWITCH_ON, Controlword.ENABLE_OPERATION)
    while time.time() < start + seconds:
        for word in words:
            frame = co.encode_rpdo1(node, co.Rpdo1(int(word), 2000))
            rig.recorder.send(frame.arbitration_id, frame.data)
        time.sleep(0.01)
    return start


def test_foreign_commands_on_a_drive_rpdo_are_a_bus_error_latched_or_not(rig: Rig) -> None:
    from supervisor.actuation.supervisor_frames import Cause
    from supervisor.vocabulary import Fault

    rig.start_drives()
    daemon = rig.start_daemon(rig.write_scenario([{"t": 0.0, **NO_HAND}], LONG))
    rig.wait_heartbeat(lambda h: h.state == "estop" and not h.faults, "latched at boot, drives healthy")
    node = rig.nodes[0]
    # latched: already stopped, but the forger is reported at once, on the bus and in the log
    forged_at = _forge_drive_commands(rig, node, 1.0)
    beat = rig.wait_heartbeat(lambda h: Fault.BUS_ERROR in h.faults, "bus_error while latched", forged_at)
    assert beat.value.state == "estop" and beat.value.latched
    named = f"another node sends commands to node {node} on 0x{0x200 + node:03X}"
    assert named in daemon.log(), daemon.tail()
    for n in rig.nodes:  # the daemon itself never powered a drive meanwhile
        assert all(r.value.target_velocity == 0 for r in rig.rpdos(n, since=forged_at)), f"node {n}"
    # idle: the forger latches an e-stop that only a reset clears
    rig.wait_heartbeat(lambda h: not h.faults, "no faults once the forger is quiet", since=time.time())
    rig.press_reset()
    idle = rig.wait_heartbeat(lambda h: h.state == "idle", "idle after a valid press")
    forged_at = _forge_drive_commands(rig, rig.nodes[1], 0.5)
    beat = rig.wait_heartbeat(lambda h: h.state == "estop", "e-stop after the foreign commands", forged_at)
    assert beat.value.cause == Cause.BUS_ERROR, beat.value
    assert all(b.value.state == "idle" for b in rig.heartbeats(since=idle.t) if b.t < forged_at)
    _still_latched(rig, 2.0, "after the forger stopped")


def test_a_forged_emcy_error_reset_does_not_let_a_reset_through(rig: Rig) -> None:
    from supervisor.actuation import canopen_frames as co
    from supervisor.vocabulary import Fault

    def emcy(code: int, register: int) -> None:
        frame = co.encode_emcy(co.Emcy(rig.nodes[0], code, register))
        rig.recorder.send(frame.arbitration_id, frame.data)

    rig.start_drives()
    # a long fault-reset hold-off: whatever clears the fault within it, it is not our fault reset
    rig.start_daemon(rig.write_scenario([{"t": 0.0, **NO_HAND}], LONG),
                     config_extra={"can": {"fault_reset_retry_s": 10.0}})  # fmt: skip
    rig.wait_heartbeat(lambda h: h.state == "estop" and not h.faults, "latched at boot, drives healthy")
    forged_at = time.time()
    emcy(0x3210, 0x05)  # stands for a genuine EMCY-only fault (the statusword is not in fault)
    rig.wait_heartbeat(lambda h: Fault.DRIVE_FAULT in h.faults, "drive_fault from the EMCY", forged_at)
    emcy(0x0000, 0x00)  # the forger's "error reset" ...
    pressed_at = time.time()
    rig.press_reset()  # ... and a valid press right behind it
    time.sleep(1.5)
    beats = rig.heartbeats(since=pressed_at)
    assert beats, "no heartbeats after the press"
    assert all(b.value.state == "estop" and Fault.DRIVE_FAULT in b.value.faults for b in beats), [
        (b.value.state, sorted(f.value for f in b.value.faults)) for b in beats
    ]
    # the drive's statusword after our fault reset clears it; then a new press resets
    rig.wait_heartbeat(lambda h: not h.faults, "fault cleared by the statusword", since=pressed_at)
    pressed_at = time.time()
    rig.press_reset()
    rig.wait_heartbeat(lambda h: h.state == "idle", "idle after a press with no fault", since=pressed_at)
