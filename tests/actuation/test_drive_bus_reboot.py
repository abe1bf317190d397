"""A drive configured again before any tick saw it reboot is still a latch (DriveBus, pure timing).

The boot process hears a drive's boot-up message on its own bus and may configure it again
before the loop's next read sees that boot-up (a configuration faster than a tick): the frame
then looks older than the new configuration. The edge notices the new configuration instead:
``drive_config`` for at least one tick (the core latches, an operator reset resumes) and a fresh
controller for that drive.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from supervisor.actuation.drive_boot import BootPhase, BootStatus
from supervisor.actuation.drive_bus import DriveBus
from supervisor.config.can import CanConfig
from supervisor.vocabulary import Fault


@dataclass
class StubBoot:
    """Both drives configured; ``generation`` per node as the test sets it."""

    generation: dict[int, int] = field(default_factory=lambda: {1: 1, 2: 1})

    def status(self, node_id: int) -> BootStatus:
        side = "left" if node_id == 1 else "right"
        generation = self.generation[node_id]
        return BootStatus(side, node_id, BootPhase.CONFIGURED, generation=generation, settled=True)

    def close(self) -> None:
        pass


def test_a_configuration_the_edge_did_not_see_coming_latches_drive_config() -> None:
    drives = DriveBus.open(CanConfig(interface="virtual", channel=f"stub-boot-{os.getpid()}"))
    boot = StubBoot()
    drives._boot = boot  # type: ignore[assignment]
    try:
        first = drives.read(0.0)
        assert Fault.DRIVE_CONFIG not in first.faults  # configured: usable
        left = drives.left
        boot.generation[1] = 2  # rebooted and configured again between two reads
        second = drives.read(0.02)
        assert Fault.DRIVE_CONFIG in second.faults
        reason = second.fault_reasons[Fault.DRIVE_CONFIG]
        assert reason == "left drive (node 1) rebooted and was configured again"
        assert drives.left is not left  # nothing the old controller concluded holds
        third = drives.read(0.04)
        assert Fault.DRIVE_CONFIG not in third.faults  # configured: the latch waits for the operator
    finally:
        drives.close()


def test_the_boots_nmt_commands_read_long_after_are_still_ours_a_foreign_one_is_not() -> None:
    # at start-up the loop first reads after the first boot settled (17 s with a silent drive):
    # the boot's own NMT commands are judged on their receive stamps, not on when a tick reads them
    import can

    from supervisor.actuation import canopen_frames as co

    channel = f"own-nmt-{os.getpid()}"
    drives = DriveBus.open(CanConfig(interface="virtual", channel=channel))
    clock = [100.0]
    drives._monotonic_clock = lambda: clock[0]
    other = can.Bus(interface="virtual", channel=channel)
    try:
        frame = co.encode_nmt(co.NmtCommand.ENTER_PRE_OPERATIONAL, 1)
        drives._announce_nmt(frame)
        other.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False))
        clock[0] += 30.0  # the loop reads it 30 s later
        assert Fault.BUS_ERROR not in drives.read(clock[0]).faults
        other.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False))
        late = drives.read(clock[0] + 0.02)  # the same bytes, not announced: another master's
        assert Fault.BUS_ERROR in late.faults
        assert late.fault_reasons[Fault.BUS_ERROR] == "another node sends NMT commands (0x000 80 01)"
    finally:
        other.shutdown()
        drives.close()
