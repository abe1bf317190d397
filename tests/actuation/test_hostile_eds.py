"""Hostile EDS files: ``check-config`` exits 2 with one message naming FILE:LINE, never a traceback
or a hang; the boot process refuses such a drive (``drive_config``) the same way.

Each case is the project's EDS with one thing broken, given to the left drive; the real
``check-config`` runs as a subprocess with a memory limit and a timeout, so an unbounded read
fails the test instead of the machine.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from hil.devices import ADI_FIRMWARE_EDS, ADI_PRODUCT_CODE, ADI_VENDOR_ID, device_eds
from supervisor.actuation.drive_setup import load_od
from supervisor.actuation.eds import PROJECT_EDS
from supervisor.config.drives import DriveSetup
from supervisor.errors import DriveConfigError

_MEMORY_LIMIT = 1 << 30
_TIMEOUT_S = 30.0
TEXT = PROJECT_EDS.read_text()


def _line(marker: str) -> int:
    return TEXT[: TEXT.index(marker)].count("\n") + 1


def _replace(old: str, new: str) -> Callable[[Path], Path]:
    def make(path: Path) -> Path:
        assert old in TEXT
        path.write_text(TEXT.replace(old, new, 1))
        return path

    return make


def _fifo(path: Path) -> Path:
    os.mkfifo(path)  # nobody writes it: reading it would block for ever
    return path


def _huge(path: Path) -> Path:
    with open(path, "wb") as fp:
        fp.truncate(64 * 1024 * 1024)  # sparse: 64 MB of zero bytes
    return path


_607F = "[607F]\nParameterName=Max profile velocity\nObjectType=0x7\nDataType=0x0007"
_1016_1 = "[1016sub1]\nParameterName=Consumer heartbeat time 1\nObjectType=0x7\nDataType=0x0007"
_6060 = "[6060]\nParameterName=Modes of operation\nObjectType=0x7\nDataType=0x0002"

_U8 = "0x0005"  # UNSIGNED8
CASES: dict[str, tuple[Callable[[Path], Path], str]] = {
    "no-section-header": (
        _replace("[FileInfo]", "; [FileInfo] lost"),
        f":{_line('[FileInfo]') + 1}: an option before any [section] header",
    ),
    "duplicate-section": (
        _replace("[6061]", "[6060]"),
        f":{_line('[6061]')}: duplicate section [6060] (first at line {_line('[6060]')})",
    ),
    "duplicate-option": (
        _replace(_6060, _6060 + "\nDataType=0x0007"),
        f":{_line('[6060]') + 4}: duplicate option DataType in [6060] (first at line {_line('[6060]') + 3})",
    ),
    "no-datatype": (
        _replace(_607F, _607F.replace("DataType=0x0007", "")),
        f":{_line('[607F]')}: [607F] has no DataType",
    ),
    "607F-unsigned8": (
        _replace(_607F, _607F.replace("0x0007", _U8)),
        f"0x607F:00 max profile velocity: the EDS types it UNSIGNED8 ({{eds}}:{_line('[607F]')}), too narrow",
    ),
    "1016-unsigned8": (
        _replace(_1016_1, _1016_1.replace("0x0007", _U8)),
        f"0x1016:01 consumer heartbeat time: the EDS types it UNSIGNED8 ({{eds}}:{_line('[1016sub1]')}), "
        "too narrow",
    ),
    "6060-visible-string": (
        _replace(_6060, _6060.replace("0x0002", "0x0009")),
        f"0x6060:00 modes of operation: the EDS types it VISIBLE_STRING ({{eds}}:{_line('[6060]')}), "
        "not an integer",
    ),
    "fifo": (_fifo, ": not a regular file (a FIFO, a device or a directory)"),
    "huge": (_huge, f": {64 * 1024 * 1024} bytes, more than an EDS may have"),
}


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (_MEMORY_LIMIT, _MEMORY_LIMIT))


def check_config(config: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "supervisor", "check-config", str(config)], capture_output=True, text=True,
        timeout=_TIMEOUT_S, check=False, preexec_fn=_limit_memory,
    )  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_a_hostile_eds_is_one_check_config_error_naming_file_and_line(tmp_path: Path, case: str) -> None:
    make, expected = CASES[case]
    eds = make(tmp_path / "drive.eds")
    config = tmp_path / "c.yaml"
    config.write_text(f"can:\n  left_drive:\n    eds: {eds}\n")
    done = check_config(config)
    out = done.stdout + done.stderr
    assert done.returncode == 2, out
    assert "Traceback" not in out
    mentions = [line for line in out.splitlines() if str(eds) in line]
    assert len(mentions) == 1, out  # one message for the one broken drive
    assert expected.format(eds=eds) in mentions[0], out


def test_dev_zero_is_refused_without_reading_it() -> None:
    with pytest.raises(DriveConfigError, match=r"node 1: EDS /dev/zero: not a regular file"):
        load_od(DriveSetup(eds="/dev/zero"), 1)


def test_check_config_refuses_an_identity_the_eds_does_not_state(tmp_path: Path) -> None:
    # the ADI controller's EDS with the default identity (vendor 0, product 0x402) passed
    # check-config, and the drive was then refused at boot
    eds = device_eds(ADI_FIRMWARE_EDS)
    if isinstance(eds, str):
        pytest.skip(eds)
    config = tmp_path / "c.yaml"
    drive = f"    eds: {eds}\n    consumer_heartbeat_ms: 0\n    external_stop_chain: true\n"
    config.write_text(f"can:\n  left_drive:\n{drive}  right_drive:\n{drive}")
    done = check_config(config)
    out = done.stdout + done.stderr
    assert done.returncode == 2 and "Traceback" not in out, out
    assert out.count("0x1018:01 vendor id: vendor_id 0x00000000, but the EDS says 0xFFFF1234") == 2, out
    config.write_text(config.read_text().replace(
        "external_stop_chain: true\n",
        f"external_stop_chain: true\n    vendor_id: {ADI_VENDOR_ID}\n    product_code: {ADI_PRODUCT_CODE}\n",
    ))  # fmt: skip
    done = check_config(config)
    assert done.returncode == 0, done.stdout + done.stderr
    note = "note: 0x1018:02 product code: product_code 0x00000000 is one of the EDS's disagreeing"
    assert note in done.stdout


@pytest.mark.parametrize("case", list(CASES))
def test_a_hostile_eds_at_run_is_drive_config_with_one_message(tmp_path: Path, case: str) -> None:
    # what `run` does with it: the drive's boot process refuses it (latched drive_config), the
    # other drive boots on; nothing raises, nothing blocks
    import can

    from supervisor.actuation.drive_boot import configure_drives
    from supervisor.config.can import CanConfig

    make, expected = CASES[case]
    eds = make(tmp_path / "drive.eds")
    channel = f"hostile-eds-{os.getpid()}-{case}"
    cfg = CanConfig.model_validate({
        "interface": "virtual", "channel": channel, "left_drive": {"eds": str(eds)},
        "sdo_timeout_s": 0.05, "boot_retries": 1,
    })  # fmt: skip
    report = configure_drives(cfg, (0.5, 1.5), lambda: can.Bus(interface="virtual", channel=channel))
    (refused,) = report.refused
    assert str(refused).startswith("node 1: ") and "\n" not in str(refused)
    assert expected.format(eds=eds) in str(refused), str(refused)
    assert [(side, node) for side, node, _ in report.waiting] == [("right", 2)]  # nobody answers here
