"""Smoke tests of the vcan runner: python-can's socketcan backend really works on vcan0.

These prove the environment (kernel CAN, can-raw, can-bcm, separate processes), not our code.
No timing assertions: inside the TCG VM everything is 10-30x slower than on the host.
"""

from __future__ import annotations

import subprocess
import sys
import time

import can
import pytest
from vcan_support import CanTarget

pytestmark = pytest.mark.vcan


def _recv_all(bus: can.BusABC, until: float) -> list[can.Message]:
    got = []
    while (left := until - time.monotonic()) > 0:
        msg = bus.recv(timeout=left)
        if msg is not None:
            got.append(msg)
    return got


def test_send_and_receive_between_two_buses(vcan: CanTarget) -> None:
    with vcan.bus() as tx, vcan.bus() as rx:
        tx.send(can.Message(arbitration_id=0x123, data=b"\x01\x02\x03", is_extended_id=False))
        msg = rx.recv(timeout=10.0)
    assert msg is not None
    assert (msg.arbitration_id, bytes(msg.data), msg.is_extended_id) == (0x123, b"\x01\x02\x03", False)
    assert msg.channel == vcan.channel


def test_kernel_filter_drops_other_ids(vcan: CanTarget) -> None:
    filters: list[can.typechecking.CanFilter] = [{"can_id": 0x200, "can_mask": 0x7FF, "extended": False}]
    with vcan.bus() as tx, vcan.bus(can_filters=filters) as rx:
        tx.send(can.Message(arbitration_id=0x201, data=b"\xaa", is_extended_id=False))
        tx.send(can.Message(arbitration_id=0x200, data=b"\xbb", is_extended_id=False))
        msg = rx.recv(timeout=10.0)
        assert msg is not None
        assert msg.arbitration_id == 0x200
        assert rx.recv(timeout=0.2) is None


def test_bcm_send_periodic_modify_and_stop(vcan: CanTarget) -> None:
    with vcan.bus() as tx, vcan.bus() as rx:
        task = tx.send_periodic(can.Message(arbitration_id=0x300, data=b"\x01", is_extended_id=False), 0.02)
        assert isinstance(task, can.ModifiableCyclicTaskABC)
        first = _recv_all(rx, time.monotonic() + 0.5)
        task.modify_data(can.Message(arbitration_id=0x300, data=b"\x02", is_extended_id=False))
        second = _recv_all(rx, time.monotonic() + 0.5)
        task.stop()
        time.sleep(0.1)  # frames queued before stop() may still arrive
        while rx.recv(timeout=0.0) is not None:
            pass
        after_stop = _recv_all(rx, time.monotonic() + 0.3)
    # the kernel BCM keeps sending on its own: several frames per half second, even in the VM
    assert len(first) >= 3 and {bytes(m.data) for m in first} == {b"\x01"}
    assert bytes(second[-1].data) == b"\x02"
    assert after_stop == []


def test_frame_from_another_process(vcan: CanTarget) -> None:
    sender = (
        "import can, sys\n"
        "with can.Bus(interface='socketcan', channel=sys.argv[1]) as b:\n"
        "    b.send(can.Message(arbitration_id=0x7A, data=b'hi', is_extended_id=False))\n"
    )
    with vcan.bus() as rx:
        subprocess.run([sys.executable, "-c", sender, vcan.channel], check=True, timeout=120)
        msg = rx.recv(timeout=10.0)
    assert msg is not None
    assert (msg.arbitration_id, bytes(msg.data)) == (0x7A, b"hi")
