"""Boot configuration by SDO against the canopen LocalNode simulator on python-can's virtual bus.

The same code runs against the real SocketCAN bus and separate drive processes in
``tests/vcan/test_drive_boot_on_vcan.py``; here it is fast enough to cover every refusal.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from hil.devices import (
    ADI_BAREBONES_EDS,
    ADI_FIRMWARE_EDS,
    ADI_PRODUCT_CODE,
    ADI_VENDOR_ID,
    device_eds,
)
from supervisor.actuation import canopen_frames as co
from supervisor.actuation.drive_boot import configure_drives
from supervisor.actuation.drive_setup import (
    DeadManKind,
    SetupReport,
    check_identity,
    load_od,
    static_errors,
)
from supervisor.actuation.eds import PROJECT_EDS
from supervisor.actuation.kinematics import BaseGeometry
from supervisor.actuation.simulated_drive import DriveSim, DriveSimOptions, Profile
from supervisor.actuation.simulated_drives import sdo_bus
from supervisor.config.can import CanConfig

MAX_SPEED = (0.5, 1.5)
_channels = itertools.count()


def _config(channel: str, **drive: object) -> CanConfig:
    return CanConfig.model_validate(
        {"interface": "virtual", "channel": channel, "left_drive": drive, "right_drive": drive}
    )


class Bench:
    """Two simulated drives on a virtual channel; :meth:`boot` runs the supervisor's configuration."""

    def __init__(self, **sim: object) -> None:
        self.channel = f"boot-{os.getpid()}-{next(_channels)}"
        cfg = CanConfig(interface="virtual", channel=self.channel)
        self.sims = [
            DriveSim(
                can.Bus(interface="virtual", channel=self.channel),
                DriveSimOptions(node_id=n, **sim),  # type: ignore[arg-type]
                sdo_bus=sdo_bus(cfg, n),
            )
            for n in (cfg.left_node_id, cfg.right_node_id)
        ]

    def boot(self, **drive: object) -> SetupReport:
        cfg = _config(self.channel, **drive)
        return configure_drives(cfg, MAX_SPEED, lambda: can.Bus(interface="virtual", channel=self.channel))

    def close(self) -> None:
        for sim in self.sims:
            sim.close()


@pytest.fixture
def bench(request: pytest.FixtureRequest) -> Iterator[Bench]:
    b = Bench(**getattr(request, "param", {}))
    yield b
    b.close()


def test_project_drive_is_configured_and_every_value_lands_in_its_dictionary(bench: Bench) -> None:
    report = bench.boot()
    assert not report.refused
    left, right = report.configured
    assert (left.side, left.node_id, right.node_id) == ("left", 1, 2)
    assert left.dead_man.kind is DeadManKind.CONSUMER_HEARTBEAT and left.dead_man.ms == 250
    sim = bench.sims[0]
    assert sim.get(0x6060) == co.PROFILE_VELOCITY_MODE
    assert sim.get(0x1016, 1) == 127 << 16 | 250  # watches the supervisor's NMT heartbeat
    assert sim.get(0x6007) == 3 and sim.get(0x605A) == 6
    assert sim.get(0x6085) > sim.get(0x6084) > 0 and sim.get(0x6083) > 0 and sim.get(0x607F) > 0
    # the PDOs the loop uses, enabled, in the loop's layout
    for pdo, (comm, mapping) in {co.Pdo.RPDO1: (0x1400, 0x1600), co.Pdo.TPDO1: (0x1800, 0x1A00),
                                 co.Pdo.TPDO2: (0x1801, 0x1A01)}.items():  # fmt: skip
        assert sim.get(comm, 1) & 0x800007FF == co.pdo_cob_id(pdo, 1)
        layout = co.PDO_LAYOUTS[pdo]
        assert [sim.get(mapping, s) >> 8 for s in range(1, sim.get(mapping, 0) + 1)] == [
            index << 8 | sub for index, sub, _ in layout
        ]
    assert left.values["0x1017:00 producer heartbeat time"] == 100


@pytest.mark.parametrize("name", [ADI_FIRMWARE_EDS, ADI_BAREBONES_EDS])
def test_adi_drive_is_configured_from_its_eds_and_has_no_dead_man(name: str) -> None:
    eds = device_eds(name)
    if isinstance(eds, str):
        pytest.skip(eds)
    bench = Bench(profile=Profile.ADI_AGV, eds=eds)
    try:
        adi = {"eds": str(eds), "vendor_id": ADI_VENDOR_ID, "product_code": ADI_PRODUCT_CODE,
               "consumer_heartbeat_ms": 0}  # fmt: skip
        refused = bench.boot(**adi)
        assert len(refused.refused) == 2 and "no dead-man" in str(refused.refused[0])
        assert "external_stop_chain: true" in str(refused.refused[0])
        report = bench.boot(**adi, external_stop_chain=True)
        assert not report.refused
        assert [d.dead_man.describe() for d in report.configured] == ["none", "none"]
        sim = bench.sims[1]
        # its defaults (RPDO1 = controlword only) are replaced by the loop's mapping
        assert sim.get(0x1600, 0) == 3 and sim.get(0x1600, 3) == 0x60FF0020
        assert sim.get(0x1A00, 3) == 0x606C0020 and sim.get(0x1A01, 1) == 0x60640020
        absent = ("0x6007", "0x605A", "0x6085", "0x1016")  # not in its dictionary: not written
        assert not any(k.startswith(absent) for k in report.configured[0].values)
        # no 0x6085: it quick-stops on 0x6084, which gets the quick stop deceleration
        geometry = BaseGeometry.from_config(CanConfig())
        quick = round(geometry.counts_per_metre * CanConfig().limits.quick_stop_deceleration_mps2)
        key = "0x6084:00 profile deceleration = quick stop deceleration (no 0x6085)"
        assert abs(report.configured[0].values[key] - quick) <= 1
        assert sim.get(0x6084) == report.configured[1].values[key]  # in the drive, read back
        # one command path: every PDO the loop does not use is disabled (bit 31), and read back
        unused = [c for c in (*range(0x1400, 0x1600), *range(0x1800, 0x1A00))
                  if sim.has(c, 1) and c not in (0x1400, 0x1800, 0x1801)]  # fmt: skip
        assert {0x1401, 0x1402, 0x1403, 0x1802, 0x1803} <= set(unused)
        for comm in unused:
            assert sim.get(comm, 1) & 0x8000_0000, f"0x{comm:04X} still valid"
            assert report.configured[1].values[f"0x{comm:04X}:01 unused PDO COB-ID"] == sim.get(comm, 1)
    finally:
        bench.close()


def _eds_with(tmp_path: Path, old: str, new: str) -> Path:
    text = PROJECT_EDS.read_text()
    assert old in text
    eds = tmp_path / "drive.eds"
    eds.write_text(text.replace(old, new, 1))
    return eds


def test_a_drive_that_reports_another_identity_than_its_eds_is_refused_naming_node_object_and_values(
    tmp_path: Path,
) -> None:
    # its firmware says product 0x1234 where the EDS (and the config) say 0x402
    eds = _eds_with(tmp_path, "DefaultValue=0x00000402", "DefaultValue=0x00001234")
    bench = Bench(eds=eds)
    try:
        report = bench.boot()
    finally:
        bench.close()
    assert not report.configured
    assert str(report.refused[0]) == (
        "node 1: 0x1018:02 product code 0x00001234, the config expects 0x00000402"
    )


def test_an_identity_the_eds_does_not_state_is_refused_before_any_traffic() -> None:
    cfg = _config("unused", product_code=0x1234)
    errors = static_errors(cfg, cfg.left_drive, 1, load_od(cfg.left_drive, 1))
    eds = PROJECT_EDS
    assert errors == [
        "0x1018:02 product code: product_code 0x00001234, but the EDS says 0x00000402 ([DeviceInfo] "
        f"ProductNumber, {eds}:{_line_of(eds, 'ProductNumber=')}; 0x1018:02 DefaultValue, "
        f"{eds}:{_line_of(eds, 'DefaultValue=0x00000402')}): the drive would be refused at boot"
    ]


def test_the_adi_eds_with_the_default_identity_is_refused_and_its_own_passes_with_a_note() -> None:
    eds = device_eds(ADI_FIRMWARE_EDS)
    if isinstance(eds, str):
        pytest.skip(eds)
    default = _config("unused", eds=str(eds), consumer_heartbeat_ms=0, external_stop_chain=True)
    errors = static_errors(default, default.left_drive, 1, load_od(default.left_drive, 1))
    assert [e.split(": ")[0] for e in errors] == ["0x1018:01 vendor id", "0x1018:02 product code"]
    assert "vendor_id 0x00000000, but the EDS says 0xFFFF1234 ([DeviceInfo] VendorNumber" in errors[0]
    own = _config("unused", eds=str(eds), vendor_id=ADI_VENDOR_ID, product_code=ADI_PRODUCT_CODE,
                  consumer_heartbeat_ms=0, external_stop_chain=True)  # fmt: skip
    od = load_od(own.left_drive, 1)
    assert static_errors(own, own.left_drive, 1, od) == []
    (note,) = check_identity(own.left_drive, od).notes  # [DeviceInfo] says 123, 0x1018:02 says 0
    assert "0x0000007B ([DeviceInfo] ProductNumber" in note and "0x00000000 (0x1018:02 DefaultValue" in note


def _line_of(path: Path, marker: str) -> int:
    text = path.read_text()
    return text[: text.index(marker)].count("\n") + 1


@pytest.mark.parametrize("bench", [{"abort_writes": {0x6083: 0x08000022}}], indirect=True)
def test_sdo_abort_is_refused_with_the_cia301_text(bench: Bench) -> None:
    report = bench.boot()
    assert str(report.refused[0]) == (
        "node 1: writing 0x6083:00 profile acceleration = 73339: SDO abort 0x08000022 (Data can not be "
        "transferred or stored to the application because of the present device state)"
    )


@pytest.mark.parametrize("bench", [{"drop_objects": (0x60FF,)}], indirect=True)
def test_an_object_the_drive_lacks_is_refused(bench: Bench) -> None:
    report = bench.boot()  # the EDS says 0x60FF exists; this drive does not have it
    assert "node 1: writing 0x1600:03 RPDO1 mapping entry 3" in str(report.refused[0])
    assert "SDO abort 0x06040041 (Object cannot be mapped to the PDO)" in str(report.refused[0])


def test_a_required_object_missing_from_the_eds_is_refused_before_any_traffic(tmp_path: Path) -> None:
    text = PROJECT_EDS.read_text()
    start = text.index("[1016]")
    end = text.index("[1018]")
    eds = tmp_path / "no_consumer_heartbeat.eds"
    eds.write_text(text[:start] + text[end:])
    cfg = _config("unused", eds=str(eds))
    errors = static_errors(cfg, cfg.left_drive, 1, load_od(cfg.left_drive, 1))
    assert errors[0].startswith("0x1016:01 consumer heartbeat time: required, but not in the EDS")
    assert "no dead-man" in errors[1]  # and without it this drive has none


def test_a_drive_with_no_quick_stop_deceleration_object_is_refused_before_any_traffic(tmp_path: Path) -> None:
    text = PROJECT_EDS.read_text()
    for index in ("[6084]", "[6085]"):  # sections are separated by a blank line
        start = text.index(index)
        text = text[:start] + text[text.index("\n\n", start) + 2 :]
    eds = tmp_path / "no_quick_stop_ramp.eds"
    eds.write_text(text)
    cfg = _config("unused", eds=str(eds))
    errors = static_errors(cfg, cfg.left_drive, 1, load_od(cfg.left_drive, 1))
    assert errors[0].startswith("0x6085 quick stop deceleration: not in the EDS")
    assert "quick_stop_deceleration_mps2 cannot be set in this drive" in errors[0]


def test_a_drive_that_never_answers_stays_waiting_for_its_boot_up_and_nothing_hangs() -> None:
    channel = f"silent-{os.getpid()}"
    quick = {"sdo_timeout_s": 0.05, "boot_retries": 2, "boot_retry_interval_s": 0.05}
    cfg = CanConfig.model_validate({"interface": "virtual", "channel": channel, **quick})
    report = configure_drives(cfg, MAX_SPEED, lambda: can.Bus(interface="virtual", channel=channel))
    assert not report.configured and not report.refused
    why = "no answer to 0x1000 in 2 tries; configured when its boot-up message or heartbeat arrives"
    assert report.waiting == (
        ("left", 1, f"waiting for boot-up ({why})"),
        ("right", 2, f"waiting for boot-up ({why})"),
    )


def test_status_shows_each_drives_dead_man_and_a_refusal(bench: Bench) -> None:
    from supervisor.cli.status import render

    report = bench.boot()
    lines = render({"drive_setup": report.as_dict()})
    assert "dead-man: left (node 1): consumer heartbeat of 250 ms, boot " in "\n".join(lines)
    refused = bench.boot(product_code=1)  # the EDS says 0x402: refused before any traffic
    text = "\n".join(render({"drive_setup": refused.as_dict()}))
    assert "REFUSED node 1: 0x1018:02 product code: product_code 0x00000001, but the EDS says" in text
