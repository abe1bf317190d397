"""The simulated CiA 402 drive (canopen LocalNode) on a real python-can bus, and as its own process.

The master side is written out by hand here (NMT, RPDO1, the NMT heartbeat of node 127, SDO
writes through the drive's own SDO server) so that the drive is tested on its own.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator

import can
import pytest

from hil.devices import ADI_FIRMWARE_EDS, device_eds
from supervisor.actuation import canopen_frames as co
from supervisor.actuation.cia402 import Controlword, DriveState
from supervisor.actuation.simulated_drive import DriveSim, DriveSimOptions, Profile

CW = Controlword
SUPERVISOR = 127


class Master:
    """The supervisor's side: NMT, RPDO1 and its NMT heartbeat each cycle."""

    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel)

    def send(self, frame: co.Frame) -> None:
        self.bus.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False))

    def cycle(
        self, controlword: int, velocity: int = 0, *, heartbeat: bool = True, rpdo: bool = True
    ) -> None:
        if rpdo:
            self.send(co.encode_rpdo1(1, co.Rpdo1(controlword, velocity)))
        if heartbeat:
            self.send(co.encode_heartbeat(SUPERVISOR, co.NmtState.OPERATIONAL))

    def received(self) -> list[can.Message]:
        out = []
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            out.append(msg)
        return out


def _sim(channel: str, **options: object) -> DriveSim:
    return DriveSim(can.Bus(interface="virtual", channel=channel), DriveSimOptions(node_id=1, **options))  # type: ignore[arg-type]


@pytest.fixture
def rig(request: pytest.FixtureRequest) -> Iterator[tuple[DriveSim, Master]]:
    channel = f"sim-{os.getpid()}-{request.node.name}"
    master = Master(channel)
    sim = _sim(channel)
    yield sim, master
    sim.close()
    master.bus.shutdown()


def _write(sim: DriveSim, index: int, subindex: int, value: int) -> None:
    """An SDO write as the master's would land (the drive's own SDO server and its checks)."""
    obj = sim.node.sdo[index]
    (obj[subindex] if hasattr(obj, "__getitem__") and sim.has(index, 1) else obj).raw = value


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


def test_a_power_cycle_stops_the_motor_forgets_the_dictionary_and_boots_again(
    rig: tuple[DriveSim, Master],
) -> None:
    sim, master = rig
    eds_default = sim.get(0x1017)
    _write(sim, 0x1017, 0, eds_default + 50)
    t = _enable(sim, master)
    t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    assert sim.velocity > 0
    master.received()
    sim.power_off()
    for _ in range(20):  # unpowered: silent, deaf to RPDOs
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    assert master.received() == []
    assert (sim.velocity, sim.state, sim.get(0x1017)) == (0.0, DriveState.SWITCH_ON_DISABLED, eds_default)
    sim.power_on()
    t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    frames = [(m.arbitration_id, bytes(m.data)) for m in master.received()]
    assert frames[0] == (0x701, b"\x00")  # the boot-up message, then pre-operational again
    assert sim.nmt_state is co.NmtState.PRE_OPERATIONAL and sim.state is DriveState.SWITCH_ON_DISABLED


def test_a_drive_switched_on_late_is_silent_until_then(request: pytest.FixtureRequest) -> None:
    channel = f"late-{os.getpid()}-{request.node.name}"
    master = Master(channel)
    sim = _sim(channel, power_on_after=3.0)
    try:
        for step in range(30):
            sim.step(step * 0.1)
        assert master.received() == [] and not sim.powered
        sim.step(3.0)
        assert next((m.arbitration_id, bytes(m.data)) for m in master.received()) == (0x701, b"\x00")
    finally:
        sim.close()
        master.bus.shutdown()


def test_follows_target_velocity_with_its_profile_ramps_and_integrates_position(
    rig: tuple[DriveSim, Master],
) -> None:
    sim, master = rig
    _write(sim, 0x6083, 0, 50_000)
    _write(sim, 0x6084, 0, 25_000)
    t = _enable(sim, master)
    velocities = []
    for _ in range(50):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
        velocities.append(sim.velocity)
    steps = [b - a for a, b in zip([0.0, *velocities], velocities, strict=False)]
    assert max(steps) == pytest.approx(50_000 * 0.01)  # 0x6083
    assert velocities[-1] == 20000
    for _ in range(10):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 0)
    assert sim.velocity == pytest.approx(20000 - 10 * 25_000 * 0.01)  # 0x6084 on the way down
    tpdo2 = [co.decode_tpdo2(bytes(m.data)) for m in master.received() if m.arbitration_id == 0x281]
    positions = [p.position_actual for p in tpdo2 if p is not None]
    assert positions == sorted(positions) and positions[-1] > 0


def test_quick_stop_ramps_with_0x6085_and_follows_the_quick_stop_option(rig: tuple[DriveSim, Master]) -> None:
    sim, master = rig
    _write(sim, 0x6085, 0, 400_000)
    t = _enable(sim, master)
    for _ in range(30):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    t = _run(sim, master, t, CW.QUICK_STOP)
    assert sim.state is DriveState.QUICK_STOP_ACTIVE and sim.velocity == pytest.approx(20000 - 4000)
    for _ in range(10):
        t = _run(sim, master, t, CW.QUICK_STOP)
    assert sim.velocity == 0.0 and sim.state is DriveState.QUICK_STOP_ACTIVE  # 0x605A = 6: stays
    _run(sim, master, t, CW.DISABLE_VOLTAGE)
    assert sim.state is DriveState.SWITCH_ON_DISABLED
    _write(sim, 0x605A, 0, 2)  # quick stop ramp, then switch on disabled by itself
    t = _enable(sim, master)
    for _ in range(30):
        t = _run(sim, master, t, CW.QUICK_STOP)
    assert sim.state is DriveState.SWITCH_ON_DISABLED


@pytest.mark.parametrize(("missing", "emcy"), [("heartbeat", 0x8130), ("rpdo", 0x8250)])
def test_dead_man_quick_stops_when_the_master_goes_quiet(
    rig: tuple[DriveSim, Master], missing: str, emcy: int
) -> None:
    sim, master = rig
    _write(sim, 0x1016, 1, SUPERVISOR << 16 | 200)  # what the boot configuration writes
    _write(sim, 0x1400, 5, 150)
    _write(sim, 0x6007, 0, 3)  # abort connection: quick stop
    t = _enable(sim, master)
    for _ in range(30):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    last_good = t
    states = []
    while t < last_good + 1.0:
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000,
                 rpdo=missing != "rpdo", heartbeat=missing != "heartbeat")  # fmt: skip
        states.append((t, sim.state))
    first_stop = next(ts for ts, s in states if s is not DriveState.OPERATION_ENABLED)
    limit = 0.2 if missing == "heartbeat" else 0.15
    assert limit < first_stop - last_good <= limit + 0.03
    assert sim.state is DriveState.QUICK_STOP_ACTIVE and sim.velocity == 0.0
    emcys = [co.decode_emcy(1, bytes(m.data)) for m in master.received() if m.arbitration_id == 0x81]
    assert [e.error_code for e in emcys if e is not None] == [emcy]


def test_without_a_configured_dead_man_nothing_stops_it(rig: tuple[DriveSim, Master]) -> None:
    sim, master = rig  # the EDS defaults: 0x1016:01 = 0, 0x1400:05 = 0
    t = _enable(sim, master)
    for _ in range(30):
        t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
    for _ in range(100):
        sim.step(t)
        t += 0.01
    assert sim.state is DriveState.OPERATION_ENABLED and sim.velocity == 20000


def test_adi_profile_has_no_dead_man_and_drops_to_switch_on_disabled_after_a_quick_stop(
    request: pytest.FixtureRequest,
) -> None:
    eds = device_eds(ADI_FIRMWARE_EDS)
    if isinstance(eds, str):
        pytest.skip(eds)
    channel = f"adi-{os.getpid()}"
    master = Master(channel)
    sim = _sim(channel, profile=Profile.ADI_AGV, eds=eds)
    try:
        assert not sim.has(0x1016) and not sim.has(0x6007) and not sim.has(0x6085)
        sim.step(0.0)
        assert sim.nmt_state is co.NmtState.OPERATIONAL  # that firmware starts straight into it
        for index, sub, value in ((0x1600, 0, 0), (0x1600, 2, 0x60600008), (0x1600, 3, 0x60FF0020),
                                  (0x1600, 0, 3), (0x1400, 5, 100), (0x6084, 0, 100_000)):  # fmt: skip
            if index == 0x1600 and sub == 0 and value == 0:
                _write(sim, 0x1400, 1, 0x80000201)
            _write(sim, index, sub, value)
        _write(sim, 0x1400, 1, 0x201)
        t = _enable(sim, master)
        for _ in range(30):
            t = _run(sim, master, t, CW.ENABLE_OPERATION, 20000)
        for _ in range(100):  # the master is gone: 0x1400:05 was accepted but is not monitored
            sim.step(t)
            t += 0.01
        assert sim.state is DriveState.OPERATION_ENABLED and sim.velocity == 20000
        for _ in range(30):
            t = _run(sim, master, t, CW.QUICK_STOP)
        assert sim.state is DriveState.SWITCH_ON_DISABLED and sim.velocity == 0.0
    finally:
        sim.close()
        master.bus.shutdown()


def test_refuses_mapping_changes_while_the_pdo_is_valid_and_unmappable_objects(
    rig: tuple[DriveSim, Master],
) -> None:
    from canopen.sdo.exceptions import SdoAbortedError

    sim, _ = rig
    with pytest.raises(SdoAbortedError) as valid:
        _write(sim, 0x1600, 0, 0)
    assert valid.value.code == 0x06010000
    _write(sim, 0x1400, 1, 0x80000201)
    with pytest.raises(SdoAbortedError) as unmappable:
        _write(sim, 0x1600, 1, 0x60830020)  # profile acceleration is not mappable
    assert unmappable.value.code == 0x06040041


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


def test_scheduled_injections() -> None:
    channel = f"sched-{os.getpid()}"
    master = Master(channel)
    sim = _sim(channel, no_heartbeat_after=0.2, silent_after=0.5)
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
        sim.close()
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


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--node", "200"], "--node must be 1..127"),
        (["--node", "1", "--profile", "adi-agv"], "--profile adi-agv needs --eds"),
    ],
)
def test_process_refuses_bad_arguments(args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hil.drive_sim", "--interface", "virtual", *args],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and message in proc.stderr
