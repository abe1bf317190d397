"""The receive path is bounded by what the bus can carry (issue 24, #10).

2500 received frames per tick once cost 108 ms a tick; a 500 kbit/s bus carries at most 212
frames in a 20 ms tick. Real python-can virtual bus, real :class:`DriveBus`; the frames are on
an id nobody uses, so only their number matters.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import can
import pytest

from supervisor.actuation.drive_bus import DriveBus
from supervisor.actuation.rx_budget import MAX_FRAMES_PER_READ, bus_capacity
from supervisor.actuation.supervisor_frames import load_codec
from supervisor.config.can import CanConfig
from supervisor.vocabulary import Fault


@pytest.fixture
def rig() -> Iterator[tuple[DriveBus, can.BusABC]]:
    cfg = CanConfig()
    channel = f"rx-budget-{uuid.uuid4()}"
    injector = can.Bus(interface="virtual", channel=channel)
    drives = DriveBus(cfg, can.Bus(interface="virtual", channel=channel), load_codec(cfg))
    yield drives, injector
    injector.shutdown()
    drives.close()


def _inject(bus: can.BusABC, n: int) -> None:
    for i in range(n):
        bus.send(can.Message(arbitration_id=0x7E0, data=bytes([i % 256]), is_extended_id=False))


def test_more_frames_than_the_bus_can_carry_in_a_tick_is_a_bus_error_and_the_read_stays_bounded(
    rig: tuple[DriveBus, can.BusABC],
) -> None:
    drives, injector = rig
    drives.read(10.0)  # the first read: nothing to judge a rate against
    _inject(injector, 2500)
    feedback = drives.read(10.02)
    capacity = bus_capacity(500_000, 0.02)
    assert capacity < 300
    assert drives.counters["rx"] == capacity  # read what the bus could have carried, no more
    assert Fault.BUS_ERROR in feedback.faults
    assert "more than a 500000 bit/s bus can carry" in feedback.fault_reasons[Fault.BUS_ERROR]
    assert drives.counters["rx_over_bus_rate"] == 1


def test_a_rate_the_bus_can_carry_is_no_error(rig: tuple[DriveBus, can.BusABC]) -> None:
    drives, injector = rig
    drives.read(10.0)
    for tick in range(1, 20):
        _inject(injector, 150)  # a busy but real bus
        feedback = drives.read(10.0 + 0.02 * tick)
        assert Fault.BUS_ERROR not in feedback.faults
    assert drives.counters["rx"] == 19 * 150 and drives.counters["rx_over_bus_rate"] == 0


def test_a_backlog_after_a_stall_is_read_over_several_ticks_and_is_no_error(
    rig: tuple[DriveBus, can.BusABC],
) -> None:
    drives, injector = rig
    drives.read(10.0)
    _inject(injector, 3 * MAX_FRAMES_PER_READ)  # queued while the loop stalled for 2 s
    reads = [drives.read(12.0 + 0.02 * i) for i in range(4)]
    assert all(Fault.BUS_ERROR not in r.faults for r in reads)
    assert drives.counters["rx"] == 3 * MAX_FRAMES_PER_READ
    # 500 per read; the third takes the last 500 and cannot know yet that nothing is left
    assert drives.counters["rx_deferred"] == 3 and drives.counters["rx_over_bus_rate"] == 0
