"""The optional bus recording through python-can's writers, read back with python-can's readers."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from supervisor.actuation.drive_bus import DriveBus
from supervisor.errors import BusOpenError
from supervisor.vocabulary import CommandAction, MotionCommand, State, StepResult

from .harness import can_target, make_config


@pytest.mark.parametrize("suffix", [".log", ".asc"])
def test_bus_log_records_what_was_sent_and_received(tmp_path: Path, suffix: str) -> None:
    interface, channel = can_target()
    path = tmp_path / f"bus{suffix}"
    cfg = make_config(interface, channel)
    can_cfg = cfg.can.model_copy(
        update={"bus_log": path, "bus_log_format": "asc" if suffix == ".asc" else "candump"}
    )
    other = can.Bus(interface=interface, channel=channel)
    drives = DriveBus.open(can_cfg)
    try:
        other.send(can.Message(arbitration_id=0x701, data=b"\x05", is_extended_id=False))
        drives.read(0.0)
        drives.write(StepResult(State.ESTOP, MotionCommand(CommandAction.ESTOP), causes=("startup",)), 0.0)
    finally:
        drives.close()
        other.shutdown()
    frames = list(can.LogReader(str(path)))
    ids = [m.arbitration_id for m in frames]
    assert ids[0] == 0x701  # received
    assert {0x010, 0x000, 0x201, 0x202, 0x110} <= set(ids[1:])  # EStop, NMT start, RPDO1 x2, heartbeat


def test_unknown_interface_is_a_clear_error() -> None:
    cfg = make_config("no-such-interface", "x")
    with pytest.raises(BusOpenError, match="cannot open CAN interface 'no-such-interface'"):
        DriveBus.open(cfg.can)
