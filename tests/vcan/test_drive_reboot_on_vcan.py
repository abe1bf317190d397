"""Drives that boot when they boot, on a real vcan0: a power cycle mid-run, a drive switched on late.

Separate processes as in ``test_drive_boot_on_vcan``: ``gesture-supervisor run`` and two
``hil.drive_sim`` drives, which take ``power cycle`` on stdin (the dictionary back to its EDS
defaults, a boot-up message). Checked from the recorded frames (kernel timestamps), the daemon's
heartbeats, log and status. No timing assertions beyond the heartbeat periods' means (the TCG VM
runs Python ~15x slower); the re-configuration time is printed for the record (``pytest -s``).
"""

from __future__ import annotations

import statistics
import time
from itertools import pairwise
from pathlib import Path

import pytest
from vcan_support import PROCESS_START_TIMEOUT_S, STATE_TIMEOUT_S, Proc, Rig, wait_until

pytestmark = [pytest.mark.vcan, pytest.mark.slow]

NO_HAND = {"hand": None}
POINT_N = {"hand": {"gesture": "pointing", "direction": "N", "confidence": 0.95}}
LONG = 600.0
BOOT_TIMEOUT_S = 4 * STATE_TIMEOUT_S  # a whole SDO configuration in the VM takes a few seconds
# the operator: reset at 1 s and 2 s, then pointing 5 s, hand down 2 s, over and over (a pointing
# hand held since before a reset is ignored until it is lowered: the next cycle drives)
CYCLE: list[dict[str, object]] = [
    {"t": 0.0, **NO_HAND}, {"t": 1.0, "reset": True}, {"t": 2.0, "reset": True},
    *[step for k in range(int(LONG // 7))
      for step in ({"t": 3.0 + 7 * k, **POINT_N}, {"t": 8.0 + 7 * k, **NO_HAND})],
]  # fmt: skip
# the same operator without the two resets: the scenario starts once both drives send heartbeats,
# and a late drive configured within 2 s of its first one took the 2 s reset (seen in CI), so the
# one reset the late-drive test counts must be the test's own press
NO_RESET_CYCLE = [step for step in CYCLE if "reset" not in step]


def _sdo_values(rig: Rig, node: int, since: float) -> dict[tuple[int, int], int]:
    """(index, subindex) -> the last value the master wrote to ``node`` or the drive answered to
    an upload (expedited transfers), since ``since``: what the drive holds as the bus saw it."""
    out: dict[tuple[int, int], int] = {}
    for msg in rig.recorder.frames([0x600 + node, 0x580 + node], since):
        data = bytes(msg.data)
        request = msg.arbitration_id == 0x600 + node
        command = 0x20 if request else 0x40  # initiate download (request) / upload (response)
        if len(data) == 8 and data[0] & 0xE3 == command | 0x03:  # expedited, size indicated
            size = 4 - (data[0] >> 2 & 3)
            out[(int.from_bytes(data[1:3], "little"), data[3])] = int.from_bytes(data[4 : 4 + size], "little")
    return out


def _adi() -> tuple[list[str], dict[str, object], Path]:
    """The ADI AGV controller's drive arguments and config (its EDS enables RPDO2/4, TPDO3/4)."""
    from hil.devices import ADI_FIRMWARE_EDS, ADI_PRODUCT_CODE, ADI_VENDOR_ID, device_eds

    eds = device_eds(ADI_FIRMWARE_EDS)
    if isinstance(eds, str):
        pytest.skip(eds)
    drive = {"eds": str(eds), "vendor_id": ADI_VENDOR_ID, "product_code": ADI_PRODUCT_CODE,
             "consumer_heartbeat_ms": 0, "external_stop_chain": True}  # fmt: skip
    config = {"can": {"left_drive": drive, "right_drive": drive}}
    return ["--profile", "adi-agv", "--eds", str(eds)], config, eds


def _unused_pdos_disabled(rig: Rig, node: int, since: float, eds: Path | None = None) -> None:
    """Every PDO the loop does not use is disabled (bit 31) as the master wrote or read it back
    since ``since`` (one the EDS has disabled already is read, not written)."""
    from supervisor.actuation.drive_setup import load_od, unused_pdos
    from supervisor.config.drives import DriveSetup

    writes = _sdo_values(rig, node, since)
    unused = unused_pdos(load_od(DriveSetup(eds=None if eds is None else str(eds)), node))
    if eds is not None:  # the project's EDS has only the loop's PDOs; the ADI one has four more
        assert {0x1401, 0x1402, 0x1403, 0x1802, 0x1803} <= set(unused), [hex(c) for c in unused]
    for comm in unused:
        assert writes.get((comm, 1), 0) & 0x8000_0000, f"node {node}: 0x{comm:04X}:01 not disabled: {writes}"


def _moving(rig: Rig, node: int, since: float, what: str) -> None:
    rig.wait_heartbeat(lambda h: h.state == "executing" and h.motion_allowed, f"executing {what}", since)
    wait_until(lambda: any(r.value.target_velocity for r in rig.rpdos(node, since)), STATE_TIMEOUT_S,
               f"motion to node {node} {what}")  # fmt: skip


def _one_reset_then_moving(rig: Rig, node: int, what: str) -> None:
    """One press of the panel's reset button (counted), and the robot drives again."""
    cleared = rig.wait_heartbeat(lambda h: not h.faults, f"no fault left {what}", time.time() - 1.0)
    assert cleared.value.state == "estop" and cleared.value.latched  # the operator decides, nothing else
    pressed = time.time()
    rig.press_reset()
    rig.wait_heartbeat(lambda h: h.state == "idle", f"the one reset accepted {what}", pressed)
    _moving(rig, node, pressed, what)


def _heartbeat_periods(rig: Rig, since: float) -> None:
    """The NMT heartbeat (0x77F) and the SupervisorHeartbeat at their configured periods.

    Judged on the median interval: under TCG a loaded host stalls the VM's loop now and then (a
    183 ms gap seen), which moves the mean (53.4 ms for 50 ms once) but not the period the loop
    keeps. The mean within 5 % is held on the host, on the ``virtual`` bus in real time
    (tests/runtime/test_drive_reboot.py), where the period is not a whole number of ticks."""
    cfg = rig.can_cfg
    for name, frame_id, period in (
        ("NMT heartbeat", 0x700 + cfg.supervisor_node_id, cfg.nmt_heartbeat_period_s),
        ("SupervisorHeartbeat", rig.codec.heartbeat_id, 0.1),  # the rig's supervisor_heartbeat_period_s
    ):
        stamps = [m.timestamp for m in rig.recorder.frames([frame_id], since)]
        gaps = sorted(b - a for a, b in pairwise(stamps))
        mean = statistics.fmean(gaps)
        p95 = gaps[int(0.95 * (len(gaps) - 1))]
        print(f"{name} 0x{frame_id:03X}: {len(gaps)} intervals, mean {mean * 1000:.2f} ms, "
              f"p95 {p95 * 1000:.1f} ms, max {gaps[-1] * 1000:.1f} ms, configured {period * 1000:g} ms")
        assert len(gaps) > 50
        median = gaps[len(gaps) // 2]
        assert median == pytest.approx(period, rel=0.05), f"{name}: median {median * 1000:.2f} ms"


def test_a_drive_power_cycled_mid_run_is_configured_again_and_moves_after_one_reset(rig: Rig) -> None:
    from supervisor.daemon.control_socket import request
    from supervisor.vocabulary import Fault

    # the ADI controller: its EDS leaves RPDO2/4 and TPDO3/4 enabled, and so does a power cycle
    left = rig.nodes[0]
    drive_args, extra, eds = _adi()
    started = time.time()
    drives = rig.start_drives({n: drive_args for n in rig.nodes})
    daemon = rig.start_daemon(rig.write_scenario(CYCLE, LONG), extra)
    _unused_pdos_disabled(rig, left, started, eds)  # the first boot: every PDO the loop does not use
    _moving(rig, left, started, "after the first boot")

    cycled = time.time()
    drives[left].command("power cycle")  # a brown-out mid-run: the drive forgets its configuration
    latched = rig.wait_heartbeat(lambda h: Fault.DRIVE_CONFIG in h.faults, "drive_config after the power "
                                 "cycle", cycled)  # fmt: skip
    assert latched.value.state == "estop" and latched.value.latched
    wait_until(lambda: "left drive (node 1) sent a boot-up message (it rebooted)" in daemon.log(),
               STATE_TIMEOUT_S, "the reboot named in the log")  # fmt: skip
    for node in rig.nodes:  # nothing drives from the tick that latched on
        assert all(r.value.target_velocity == 0 for r in rig.rpdos(node, latched.t + 0.5)), f"node {node}"
    again = rig.wait_heartbeat(lambda h: Fault.DRIVE_CONFIG not in h.faults, "configured again", latched.t)
    print(f"re-configuration after the power cycle: {again.t - cycled:.2f} s (to drive_config cleared)")
    _unused_pdos_disabled(rig, left, cycled, eds)  # configured again, every write read back
    boot = request(rig.work / "control.sock", {"cmd": "status"})["drive_boot"]
    assert boot["left"]["phase"] == "configured" and boot["left"]["configurations"] == 2, boot
    assert boot["right"]["configurations"] == 1, boot  # the other drive was left alone

    _one_reset_then_moving(rig, left, "after the power cycle")  # no daemon restart
    assert daemon.alive, daemon.tail()


def test_a_drive_switched_on_3_s_after_the_daemon_is_configured_when_it_boots(rig: Rig) -> None:
    from supervisor.daemon.control_socket import request
    from supervisor.vocabulary import Fault

    left, right = rig.nodes
    started = time.time()
    rig.start_drives(nodes=[right])
    daemon = rig.start_daemon(rig.write_scenario(NO_RESET_CYCLE, LONG))
    first = rig.heartbeats(started)[0]
    waiting = rig.heartbeats_through(first.t, first.t + 3.0, "3 s of the daemon without its left drive")
    assert all(Fault.DRIVE_CONFIG in b.value.faults and b.value.state == "estop" for b in waiting)
    boot = request(rig.work / "control.sock", {"cmd": "status"})["drive_boot"]
    assert boot["left"]["phase"] == "waiting for boot-up" and boot["right"]["phase"] == "configured", boot

    switched_on = time.time()
    late = rig.start("drive1", rig.drive_argv(left), stdin=True)
    wait_until(lambda: rig.recorder.frames([0x700 + left], switched_on) or not late.alive,
               PROCESS_START_TIMEOUT_S, "the late drive's boot-up message")  # fmt: skip
    booted = rig.recorder.frames([0x700 + left], switched_on)[0]
    assert bytes(booted.data) == b"\x00", booted  # its boot-up message comes first
    again = rig.wait_heartbeat(lambda h: Fault.DRIVE_CONFIG not in h.faults, "the late drive configured",
                               booted.timestamp)  # fmt: skip
    print(f"late drive: configured {again.t - booted.timestamp:.2f} s after its boot-up message")
    _unused_pdos_disabled(rig, left, switched_on)
    _one_reset_then_moving(rig, left, "with the late drive")

    _heartbeat_periods(rig, first.t)
    assert "another node sends" not in daemon.log(), daemon.tail()  # the boot's NMT commands are ours

    # a second master on our NMT heartbeat id (what the drives' dead-man watches) is a bus_error
    forged = time.time()
    rig.recorder.send(0x700 + rig.can_cfg.supervisor_node_id, b"\x05")
    from supervisor.actuation.supervisor_frames import Cause

    # one frame is a fault for one tick: the SupervisorHeartbeat (every 100 ms here) may not carry
    # it among its faults, but the e-stop it latched names it as its cause
    beat = rig.wait_heartbeat(lambda h: h.state == "estop" and h.cause == Cause.BUS_ERROR,
                              "the e-stop bus_error latched after 0x77F", forged)  # fmt: skip
    assert beat.value.latched
    wait_until(lambda: "another node sends on our id 0x77F" in daemon.log(), STATE_TIMEOUT_S, "the log")
    _assert_alive(daemon)


def _assert_alive(daemon: Proc) -> None:
    assert daemon.alive, daemon.tail()
