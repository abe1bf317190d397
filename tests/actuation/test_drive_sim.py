"""The simulated CiA 402 drive on a real python-can bus, and as its own process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator

import can
import pytest

from hil.drive_sim import DriveSim, DriveSimOptions
from supervisor.actuation import canopen_frames as co
from supervisor.actuation.cia402 import Controlword, DriveState
from supervisor.actuation.supervisor_frames import Cause, HeartbeatFields, load_codec
from supervisor.config.can import CanConfig
from supervisor.vocabulary import State

CODEC = load_codec(CanConfig())
CW = Controlword


class Master:
    """The supervisor's side, written out by hand: NMT, RPDO1 and SupervisorHeartbeat each cycle."""

    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.counter = 0

    def send(self, frame: co.Frame) -> None:
        self.bus.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False))

    def cycle(
        self, controlword: int, velocity: int = 0, *, heartbeat: bool = True, rpdo: bool = True
    ) -> None:
        if rpdo:
            self.send(co.encode_rpdo1(1, co.Rpdo1(controlword, velocity)))
        if heartbeat:
            hb = HeartbeatFields(State.EXECUTING, Cause.NONE, 1.0, frozenset(), False, True, self.counter)
            self.send(CODEC.encode_heartbeat(hb))
            self.counter += 1

    def received(self) -> list[can.Message]:
        out = []
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            out.append(msg)
        return out


@pytest.fixture
def rig(request: pytest.FixtureRequest) -> Iterator[tuple[DriveSim, Master]]:
    channel = f"sim-{os.getpid()}-{request.node.name}"
    master = Master(channel)
    sim = DriveSim(can.Bus(interface="virtual", channel=channel), DriveSimOptions(node_id=1), codec=CODEC)
    yield sim, master
    sim.bus.shutdown()
    master.bus.shutdown()


def _run(sim: DriveSim, master: Master, t: float, controlword: int, velocity: int = 0, **kw: bool) -> float:
    master.cycle(controlword, velocity, **kw)
    sim.step(t)
    return t + 0.01


def _enable(sim: DriveSim, master: Master) -> float:
    t = 0.0
    sim.step(t)
    master.send(co.encode_nmt(co.NmtCommand.START, 1))
    for cw in (CW.DISABLE_VOLTAGE, CW.SHUTDOWN, CW.SWITCH_ON, CW.ENABLE_OPERATION):
        t = _run(sim, master, t + 0.01, cw)
    assert sim.state is DriveState.OPERATION_ENABLED
    return t


def test_boot_up_then_pre_operational_and_no_pdos_until_started(rig: tuple[DriveSim, Master]) -> None:
    sim, master = rig
    sim.step(0.0)
    frames = master.received()
    assert [(m.arbitration_id, bytes(m.data)) for m in frames] == [(0x701, b"\x00"), (0x701, b"\x7f")]
    master.cycle(CW.SHUTDOWN)
    sim.step(0.01)
    assert sim.state is DriveState.SWITCH_ON_DISABLED  # RPDOs are ignored in pre-operational


def test_follows_target_velocity_with_its_acceleration_limit_and_integrates_position(
    rig: tuple[DriveSim, Master],
) -> None:
    sim, master = rig
    t = _enable(sim, master)
    velocities = []
    for _ in range(50):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
        velocities.append(sim.velocity)
    steps = [b - a for a, b in zip([0.0, *velocities], velocities, strict=False)]
    assert max(steps) <= sim.options.acceleration * 0.01 + 1e-6
    assert velocities[-1] == 20000
    tpdo2 = [co.decode_tpdo2(bytes(m.data)) for m in master.received() if m.arbitration_id == 0x281]
    positions = [p.position_actual for p in tpdo2 if p is not None]
    assert positions == sorted(positions) and positions[-1] > 0


def test_quick_stop_ramps_down_and_waits_for_disable(rig: tuple[DriveSim, Master]) -> None:
    sim, master = rig
    t = _enable(sim, master)
    for _ in range(30):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    t = _run(sim, master, t, CW.QUICK_STOP)
    assert sim.state is DriveState.QUICK_STOP_ACTIVE and 0 < sim.velocity < 20000
    for _ in range(20):
        t = _run(sim, master, t, CW.QUICK_STOP)
    assert sim.velocity == 0.0 and sim.state is DriveState.QUICK_STOP_ACTIVE
    _run(sim, master, t, CW.DISABLE_VOLTAGE)
    assert sim.state is DriveState.SWITCH_ON_DISABLED


@pytest.mark.parametrize("missing", ["rpdo", "heartbeat"])
def test_watchdog_quick_stops_then_faults_without_rpdo_or_supervisor_heartbeat(
    rig: tuple[DriveSim, Master], missing: str
) -> None:
    sim, master = rig
    t = _enable(sim, master)
    for _ in range(30):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    last_good = t
    states = []
    while t < last_good + 1.0:
        t = _run(
            sim,
            master,
            t,
            CW.ENABLE_OPERATION,
            20000,
            rpdo=missing != "rpdo",
            heartbeat=missing != "heartbeat",
        )
        states.append((t, sim.state))
    first_stop = next(ts for ts, s in states if s is not DriveState.OPERATION_ENABLED)
    assert first_stop - last_good <= sim.options.timeout + 0.02
    assert DriveState.QUICK_STOP_ACTIVE in {s for _, s in states}
    assert sim.state is DriveState.FAULT and sim.velocity == 0.0
    emcy = [co.decode_emcy(1, bytes(m.data)) for m in master.received() if m.arbitration_id == 0x81]
    assert [e.error_code for e in emcy if e is not None] == [0x8130]


def test_repeated_supervisor_heartbeat_frames_do_not_feed_the_watchdog(rig: tuple[DriveSim, Master]) -> None:
    sim, master = rig
    t = _enable(sim, master)
    frozen = CODEC.encode_heartbeat(
        HeartbeatFields(State.EXECUTING, Cause.NONE, 1.0, frozenset(), False, True, 99)
    )
    for _ in range(40):
        master.cycle(CW.ENABLE_OPERATION, 1000, heartbeat=False)
        master.send(frozen)  # a stuck sender repeating one frame
        sim.step(t)
        t += 0.01
    assert sim.state in (DriveState.QUICK_STOP_ACTIVE, DriveState.FAULT)


def test_injected_fault_then_fault_reset_on_rising_edge_only(rig: tuple[DriveSim, Master]) -> None:
    sim, master = rig
    t = _enable(sim, master)
    sim.raise_fault()
    for _ in range(30):
        t = _run(sim, master, t, CW.QUICK_STOP)
    assert sim.state is DriveState.FAULT
    t = _run(sim, master, t, CW.FAULT_RESET)
    assert sim.state is DriveState.SWITCH_ON_DISABLED
    assert sim.emcy_sent == [0x4210, 0x0000]


def test_scheduled_injections(request: pytest.FixtureRequest) -> None:
    channel = f"sched-{os.getpid()}"
    master = Master(channel)
    opts = DriveSimOptions(node_id=1, no_heartbeat_after=0.2, silent_after=0.5)
    sim = DriveSim(can.Bus(interface="virtual", channel=channel), opts, codec=CODEC)
    try:
        seen: list[tuple[float, int]] = []
        t = 0.0
        master.send(co.encode_nmt(co.NmtCommand.START, 1))
        while t < 0.8:
            sim.step(t)
            seen += [(t, m.arbitration_id) for m in master.received()]
            t += 0.01
        heartbeats = [ts for ts, cob in seen if cob == 0x701]
        tpdos = [ts for ts, cob in seen if cob == 0x181]
        assert heartbeats and max(heartbeats) < 0.2 + 1e-9
        assert tpdos and 0.45 < max(tpdos) < 0.5 + 1e-9
    finally:
        sim.bus.shutdown()
        master.bus.shutdown()


def test_process_prints_ready_obeys_stdin_commands_and_exits_0() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hil.drive_sim", "--interface", "virtual", "--channel", "proc", "--node", "3",
         "--duration", "0.5", "--fail-after", "0.1"],
        input="status\nheartbeat off\nbogus\n", capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    events = [json.loads(line) for line in proc.stdout.splitlines()]
    kinds = [e["event"] for e in events]
    assert kinds[0] == "ready" and kinds[-1] == "exit"
    assert {"status", "injected", "fault", "error"} <= set(kinds)
    assert any(e["event"] == "error" and e["unknown_command"] == "bogus" for e in events)


def test_process_refuses_bad_arguments() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hil.drive_sim", "--interface", "virtual", "--node", "200"],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and "--node must be 1..127" in proc.stderr
