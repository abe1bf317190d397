"""Helpers of the vcan suite (imported by its conftest and tests): target probe, processes, recorder."""

from __future__ import annotations

import socket
from dataclasses import dataclass

import can

ENV = "GESTURE_SUPERVISOR_TEST_CAN"


@dataclass(frozen=True)
class CanTarget:
    """The SocketCAN interface under test."""

    interface: str
    channel: str

    def bus(self, **kwargs: object) -> can.BusABC:
        """A new python-can bus on the channel (close it, or use it as a context manager)."""
        return can.Bus(interface=self.interface, channel=self.channel, **kwargs)


def probe(spec: str) -> CanTarget | str:
    interface, sep, channel = spec.partition(":")
    if not sep or interface != "socketcan" or not channel:
        return f"{ENV}={spec!r}: expected 'socketcan:CHANNEL'"
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no AF_CAN socket support"
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((channel,))
    except OSError as exc:
        return (
            f"SocketCAN {channel} not usable here ({exc.strerror or exc}); "
            "run hil/run-vcan-tests (boots a CAN-capable VM when the kernel has no CAN)"
        )
    return CanTarget(interface, channel)
