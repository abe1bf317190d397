"""Whatever a drive answers to an SDO request refuses it with one line, never a traceback or a hang.

A scripted drive on python-can's ``virtual`` bus answers node 1's SDO requests the odd way each
case names (a real drive's firmware bug, a second device on the same node id, a bit flip the CRC
missed); node 2 never answers (it stays waiting for its boot-up). The boot process
(:func:`~supervisor.actuation.drive_boot.configure_drives`) must settle with node 1 refused,
naming the node and the object, within its bounded time.
"""

from __future__ import annotations

import itertools
import os
import struct
import threading
from collections.abc import Callable

import can
import pytest

from supervisor.actuation.drive_boot import configure_drives
from supervisor.config.can import CanConfig

_channels = itertools.count()
Answer = Callable[[bytes], list[bytes]]  # the request's 8 bytes -> the frames answered


def _expedited(size: int) -> Answer:
    """An expedited upload answer holding ``size`` bytes (size indicated)."""

    def answer(request: bytes) -> list[bytes]:
        command = 0x43 | (4 - size) << 2
        return [bytes([command]) + request[1:4] + bytes(range(1, size + 1)).ljust(4, b"\0")]

    return answer


def _segmented(toggles: Callable[[int], int]) -> Answer:
    """A segmented upload (size not indicated) whose segments never end; ``toggles(k)`` is the
    toggle bit the k-th segment carries."""
    count = itertools.count()

    def answer(request: bytes) -> list[bytes]:
        if request[0] & 0xE0 == 0x40:  # initiate upload
            return [bytes([0x40]) + request[1:4] + b"\0\0\0\0"]
        if request[0] & 0xE0 == 0x60:  # upload segment: 7 more bytes, not the last
            return [bytes([toggles(next(count)) << 4]) + b"\xaa" * 7]
        return []

    return answer


_READING = "reading 0x1000:00 device type: "
CASES: dict[str, tuple[Answer, str]] = {
    "short-frame": (lambda request: [b"\x43"], _READING + "malformed SDO answer"),
    "one-byte": (_expedited(1), _READING + "answered 1 bytes, its type has 4"),
    "wrong-size": (_expedited(2), _READING + "answered 2 bytes, its type has 4"),
    "endless": (_segmented(lambda k: k % 2), _READING + "the drive sends more than 8 bytes"),
    "wrong-toggle": (_segmented(lambda k: 1), _READING + "SDO failed: Toggle bit mismatch"),
    "other-object": (
        lambda request: [bytes([0x43, 0x18, 0x10, 0x01]) + struct.pack("<I", 0x192)],
        _READING + "SDO failed: Node returned a value for 0x1018:01 instead",
    ),
}


class ScriptedDrive(can.Listener):
    """Answers node 1's SDO requests with ``answer``; sends nothing else."""

    def __init__(self, channel: str, answer: Answer) -> None:
        self._bus = can.Bus(interface="virtual", channel=channel)
        self._answer = answer
        self._lock = threading.Lock()
        self._notifier = can.Notifier(self._bus, [self])

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id != 0x601:
            return
        with self._lock:
            for data in self._answer(bytes(msg.data).ljust(8, b"\0")):
                self._bus.send(can.Message(arbitration_id=0x581, data=data, is_extended_id=False))

    def close(self) -> None:
        self._notifier.stop()
        self._bus.shutdown()


@pytest.mark.parametrize("case", list(CASES))
def test_an_odd_sdo_answer_refuses_the_drive_naming_node_and_object(case: str) -> None:
    answer, expected = CASES[case]
    channel = f"odd-sdo-{os.getpid()}-{next(_channels)}"
    quick = {"sdo_timeout_s": 0.2, "boot_retries": 1, "boot_retry_interval_s": 0.05, "boot_time_limit_s": 5.0}
    cfg = CanConfig.model_validate({"interface": "virtual", "channel": channel, **quick})
    drive = ScriptedDrive(channel, answer)
    try:
        report = configure_drives(cfg, (0.5, 1.5), lambda: can.Bus(interface="virtual", channel=channel))
    finally:
        drive.close()
    assert not report.configured
    (refused,) = report.refused  # node 1, in one line; node 2 never answered: waiting, not refused
    assert str(refused).startswith(f"node 1: {expected}"), str(refused)
    assert "\n" not in str(refused) and "Traceback" not in str(refused)
    assert [(side, node) for side, node, _ in report.waiting] == [("right", 2)]
