"""Real CiA 402 behaviour on a real vcan0: boot configuration by SDO, dead-man, stops, limits.

Separate processes: ``gesture-supervisor run`` configures two ``hil.drive_sim`` drive processes
(canopen ``LocalNode`` from an EDS: the project's, or the Analog Devices AGV controller's from
``GESTURE_SUPERVISOR_DEVICES``, skipped saying why when absent) by SDO before its loop starts.
Checked from the daemon's log and status, the recorded frames and the drives' own velocity reports.

Timing: only ratios and 10x tolerances (the TCG VM runs Python ~15x slower); the measured times
(SDO boot per drive, SIGKILL to standstill) are printed for the record (``pytest -s``).
"""

from __future__ import annotations

import json
import re
import signal
import time
from collections.abc import Sequence
from itertools import pairwise
from pathlib import Path

import pytest
from vcan_support import DRIVE_TIMEOUT_S, STATE_TIMEOUT_S, Proc, Rig, wait_until

from hil.devices import ADI_BAREBONES_EDS, ADI_FIRMWARE_EDS, ADI_PRODUCT_CODE, ADI_VENDOR_ID, device_eds

pytestmark = [pytest.mark.vcan, pytest.mark.slow]

NO_HAND = {"hand": None}
POINT_N = {"hand": {"gesture": "pointing", "direction": "N", "confidence": 0.95}}
OPEN_PALM = {"hand": {"gesture": "open_palm", "confidence": 0.95}}
RESET = [{"t": 0.0, **NO_HAND}, {"t": 1.0, "reset": True}, {"t": 2.0, "reset": True}]
LONG = 600.0
_CONFIGURED = re.compile(r"drive_config: (left|right) drive \(node (\d+)\): .* configured by SDO in (\d+) ms")


def _adi(name: str, *, external_stop_chain: bool) -> tuple[Path, dict[str, object]]:
    eds = device_eds(name)
    if isinstance(eds, str):
        pytest.skip(eds)
    drive = {"eds": str(eds), "vendor_id": ADI_VENDOR_ID, "product_code": ADI_PRODUCT_CODE,
             "consumer_heartbeat_ms": 0, "external_stop_chain": external_stop_chain}  # fmt: skip
    return eds, {"can": {"left_drive": drive, "right_drive": drive}}


def _boot_times(daemon: Proc) -> dict[str, int]:
    return {m.group(1): int(m.group(3)) for m in _CONFIGURED.finditer(daemon.log())}


def _wait_configured(daemon: Proc) -> dict[str, int]:
    found = wait_until(lambda: len(_boot_times(daemon)) == 2 or not daemon.alive, 4 * STATE_TIMEOUT_S,
                       "both drives configured by SDO")  # fmt: skip
    assert daemon.alive and found, daemon.tail()
    times = _boot_times(daemon)
    print(f"SDO boot per drive (ms): {times}")
    return times


def _wait_refused(rig: Rig, daemon: Proc) -> str:
    from supervisor.vocabulary import Fault

    # the refused drive is heard: drive_config alone, no drive_heartbeat_lost beside it (a CI run
    # had both in the first such heartbeat, the TCG VM loaded by the host: a drive's heartbeat late
    # once; a drive not heard at all would never get here)
    beat = rig.wait_heartbeat(
        lambda h: Fault.DRIVE_CONFIG in h.faults and Fault.DRIVE_HEARTBEAT_LOST not in h.faults,
        "a heartbeat with drive_config and without drive_heartbeat_lost",
    )
    assert beat.value.state == "estop" and beat.value.latched
    wait_until(lambda: "refused" in daemon.log(), STATE_TIMEOUT_S, "the refusal in the log")
    return next(line for line in daemon.log().splitlines() if "refused" in line)


def _no_power_ever(rig: Rig, daemon: Proc) -> None:
    """Through 3 s more of the daemon's heartbeats (recorded, not slept for), it never powered a drive."""
    from supervisor.actuation.cia402 import Controlword

    now = time.time()
    rig.heartbeats_through(now, now + 3.0, "3 s more of the refused drives")
    assert daemon.alive, daemon.tail()
    powering = {Controlword.SHUTDOWN, Controlword.SWITCH_ON, Controlword.ENABLE_OPERATION}
    for node in rig.nodes:
        words = {r.value.controlword for r in rig.rpdos(node)}
        assert words and not words & powering, f"node {node}: {words}"


@pytest.mark.parametrize("eds_name", ["project", ADI_FIRMWARE_EDS, ADI_BAREBONES_EDS])
def test_boot_configuration_by_sdo_then_the_robot_drives(rig: Rig, eds_name: str) -> None:
    extra: dict[str, object] = {}
    drive_args: list[str] = []
    if eds_name != "project":
        eds, extra = _adi(eds_name, external_stop_chain=True)
        drive_args = ["--profile", "adi-agv", "--eds", str(eds)]
    rig.start_drives({n: drive_args for n in rig.nodes})
    daemon = rig.start_daemon(rig.write_scenario([*RESET, {"t": 3.0, **POINT_N}], LONG), extra)
    times = _wait_configured(daemon)
    assert set(times) == {"left", "right"}
    if eds_name != "project":
        assert "external_stop_chain: true" in daemon.log()  # the acknowledgement, printed at start-up
    wait_until(lambda: any(r.value.target_velocity for r in rig.rpdos(rig.nodes[0])), 2 * STATE_TIMEOUT_S,
               "motion on the mapping the boot configuration wrote")  # fmt: skip
    sdo = rig.recorder.frames([0x600 + n for n in rig.nodes])
    assert len(sdo) > 40  # every write and its read-back went over the bus
    from supervisor.daemon.control_socket import request

    setup = request(rig.work / "control.sock", {"cmd": "status"})["drive_setup"]  # status shows it ...
    expected = "none" if eds_name != "project" else f"consumer heartbeat of {int(DRIVE_TIMEOUT_S * 1000)} ms"
    assert setup["left"]["dead_man"] == expected
    assert setup["right"]["values"]["0x6060:00 modes of operation"] == 3
    journal = rig.work / "journal" / "journal.jsonl"  # ... and so does the journal
    wait_until(lambda: journal.exists() and '"drive_config"' in journal.read_text(), STATE_TIMEOUT_S, "jnl")


def test_wrong_identity_is_refused(rig: Rig) -> None:
    # the drive's firmware reports another product than its EDS (and the config) say: its answer
    # to the 0x1018:02 upload refuses it (a config that contradicts the EDS is check-config's error)
    from supervisor.actuation.eds import PROJECT_EDS

    other = rig.work / "other_product.eds"
    other.write_text(PROJECT_EDS.read_text().replace("DefaultValue=0x00000402", "DefaultValue=0x00000999", 1))
    rig.start_drives({rig.nodes[1]: ["--eds", str(other)]})
    daemon = rig.start_daemon(rig.write_scenario([*RESET, {"t": 3.0, **POINT_N}], LONG))
    line = _wait_refused(rig, daemon)
    assert "node 2: 0x1018:02 product code 0x00000999, the config expects 0x00000402" in line
    _no_power_ever(rig, daemon)


@pytest.mark.parametrize(
    ("drive_arg", "message"),
    [
        ("--abort-write=0x6085=0x08000022", "writing 0x6085:00 quick stop deceleration = 122231: SDO abort "
         "0x08000022 (Data can not be transferred or stored to the application because of the present "
         "device state)"),
        ("--drop-object=0x60FF", "writing 0x1600:03 RPDO1 mapping entry 3 = 0x60FF0020: SDO abort 0x06040041 "
         "(Object cannot be mapped to the PDO)"),
    ],
    ids=["sdo_abort", "missing_object"],
)  # fmt: skip
def test_sdo_abort_or_missing_object_is_refused(rig: Rig, drive_arg: str, message: str) -> None:
    rig.start_drives({rig.nodes[0]: [drive_arg]})
    daemon = rig.start_daemon(rig.write_scenario([*RESET, {"t": 3.0, **POINT_N}], LONG))
    line = _wait_refused(rig, daemon)
    assert f"node 1: {message}" in line, line
    _no_power_ever(rig, daemon)


def test_adi_drive_without_external_stop_chain_is_refused_for_motion(rig: Rig) -> None:
    eds, extra = _adi(ADI_FIRMWARE_EDS, external_stop_chain=False)
    rig.start_drives({n: ["--profile", "adi-agv", "--eds", str(eds)] for n in rig.nodes})
    daemon = rig.start_daemon(rig.write_scenario([*RESET, {"t": 3.0, **POINT_N}], LONG), extra)
    _wait_refused(rig, daemon)
    # both drives are refused at once (before any traffic), in either order
    wait_until(lambda: "right drive (node 2): refused" in daemon.log() and "left drive (node 1): refused"
               in daemon.log(), STATE_TIMEOUT_S, "both refusals in the log")  # fmt: skip
    line = next(x for x in daemon.log().splitlines() if "left drive (node 1): refused" in x)
    assert "node 1: no dead-man: nothing on this drive stops it when the supervisor dies" in line
    assert "declare it with external_stop_chain: true" in line
    _no_power_ever(rig, daemon)


def test_sigkill_full_profile_drive_quick_stops_within_its_consumer_heartbeat(rig: Rig) -> None:
    from supervisor.actuation.cia402 import DriveState

    rig.start_drives()
    daemon = rig.start_daemon(rig.write_scenario([*RESET, {"t": 3.0, **POINT_N}], LONG))
    _wait_configured(daemon)

    def moving() -> bool:
        return all(any(s.value[0] == DriveState.OPERATION_ENABLED and s.value[1].velocity_actual > 0
                       for s in rig.tpdo1s(n)) for n in rig.nodes)  # fmt: skip

    wait_until(moving, 2 * STATE_TIMEOUT_S, "both drives moving")
    killed_at = time.time()
    daemon.signal(signal.SIGKILL)
    last_heartbeat = rig.recorder.frames([0x77F])[-1].timestamp  # the supervisor's NMT heartbeat

    def standstill(node: int) -> float | None:
        after = rig.tpdo1s(node, since=killed_at)
        quick = DriveState.QUICK_STOP_ACTIVE
        stopped = (s.t for s in after if s.value[0] == quick and not s.value[1].velocity_actual)
        return next(stopped, None)

    for node in rig.nodes:
        stopped_t = wait_until(lambda n=node: standstill(n), 10 * DRIVE_TIMEOUT_S + STATE_TIMEOUT_S,
                               f"drive {node} at standstill")  # fmt: skip
        assert isinstance(stopped_t, float)
        after = rig.tpdo1s(node, since=killed_at)
        began = next(s.t for s in after if s.value[0] != DriveState.OPERATION_ENABLED)
        print(f"node {node}: SIGKILL -> quick stop {began - killed_at:.3f} s, -> standstill "
              f"{stopped_t - killed_at:.3f} s (last NMT heartbeat {killed_at - last_heartbeat:+.3f} s before "
              f"the kill; consumer heartbeat {DRIVE_TIMEOUT_S} s)")  # fmt: skip
        assert began - last_heartbeat > DRIVE_TIMEOUT_S * 0.9  # not before its consumer heartbeat time
        assert stopped_t - killed_at < 10 * DRIVE_TIMEOUT_S
        emcy = rig.recorder.frames([0x080 + node], since=killed_at)
        assert any(bytes(m.data[:2]) == b"\x30\x81" for m in emcy), "no EMCY 0x8130 (heartbeat error)"


def _velocity_reports(proc: Proc) -> list[dict[str, object]]:
    return [e for line in proc.log().splitlines() if line.startswith("{")
            and (e := json.loads(line)).get("event") == "velocity"]  # fmt: skip


def _ramp_downs(reports: Sequence[dict[str, object]]) -> list[tuple[str, float]]:
    """(state, deceleration in counts/s²) of each ramp from a peak down to zero.

    The slope is taken between the first and the last report strictly inside the ramp (the drive
    integrates with its own cycle time, so those lie exactly on it, however late a cycle came).
    """
    out: list[tuple[str, float]] = []
    inside: list[tuple[float, int, str]] = []
    for prev, cur in pairwise(reports):
        v_prev, v_cur = abs(int(str(prev["velocity"]))), abs(int(str(cur["velocity"])))
        if v_cur >= v_prev:
            inside = []
        elif v_cur > 0:
            inside.append((float(str(cur["t"])), v_cur, str(cur["state"])))
        elif len(inside) >= 2:
            (t0, v0, state), (t1, v1, _) = inside[0], inside[-1]
            out.append((state, (v0 - v1) / (t1 - t0)))
            inside = []
    return out


def test_controlled_stop_ramp_differs_from_quick_stop_and_no_rpdo_exceeds_the_limit(rig: Rig) -> None:
    from supervisor.actuation.accel_limit import max_wheel_step
    from supervisor.actuation.cia402 import Controlword
    from supervisor.actuation.kinematics import BaseGeometry
    from supervisor.config.can import CanConfig

    drives = rig.start_drives({n: ["--report-velocity"] for n in rig.nodes})
    scenario = rig.write_scenario(
        [*RESET, {"t": 3.0, **POINT_N}, {"t": 7.0, **NO_HAND}, {"t": 10.0, **POINT_N},
         {"t": 14.0, **OPEN_PALM}, {"t": 14.6, **NO_HAND}],
        duration=LONG,
    )  # fmt: skip
    daemon = rig.start_daemon(scenario)
    _wait_configured(daemon)
    rig.wait_heartbeat(lambda h: h.state == "estop" and h.cause.name == "ESTOP_GESTURE", "open-palm e-stop")

    def quick_stops_done() -> bool:
        return all(any(state == "quick_stop_active" for state, _ in _ramp_downs(_velocity_reports(drives[n])))
                   for n in rig.nodes)  # fmt: skip

    wait_until(quick_stops_done, STATE_TIMEOUT_S, "both drives' quick stop ramps down to zero")
    cfg = CanConfig()
    geometry = BaseGeometry.from_config(cfg)
    stop_decel = geometry.counts_per_metre * cfg.limits.stop_deceleration_mps2  # 0x6084
    quick_decel = geometry.counts_per_metre * cfg.limits.quick_stop_deceleration_mps2  # 0x6085
    for node in rig.nodes:
        ramps = _ramp_downs(_velocity_reports(drives[node]))
        controlled = [d for state, d in ramps if state == "operation_enabled"]
        quick = [d for state, d in ramps if state == "quick_stop_active"]
        print(f"node {node}: ramps down (state, counts/s²): {[(s, round(d)) for s, d in ramps]}; "
              f"0x6084 {stop_decel:.0f}, 0x6085 {quick_decel:.0f}")  # fmt: skip
        assert controlled and quick, ramps
        # the limiter's ramp, never faster than 0x6084 (the slope's end points sit on RPDOs that
        # arrive with the loop's jitter, a tick in a 12-tick ramp)
        assert controlled[0] <= stop_decel * 1.25
        assert quick[0] == pytest.approx(quick_decel, rel=0.05)  # the drive's own quick stop ramp
        assert quick[0] > 2 * controlled[0]
        # the acceleration limit as a property of every RPDO the daemon sent (quick stops excepted)
        step = max_wheel_step(cfg.limits, cfg.track_width_m, geometry.counts_per_metre, 0.05)
        rpdos = rig.rpdos(node)
        assert any(r.value.target_velocity for r in rpdos)
        for a, b in pairwise(rpdos):
            if b.value.controlword != Controlword.QUICK_STOP:
                assert abs(b.value.target_velocity - a.value.target_velocity) <= step + 1, (a, b)
