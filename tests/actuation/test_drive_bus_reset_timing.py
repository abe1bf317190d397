"""A reset button held through a loop stall must stay one press.

The panel keeps sending ``Pressed`` frames while the button is held. If the loop stalls for longer
than ``reset_release_timeout_s``, those frames wait in the socket queue; judged at the tick that
finally reads them, the gap would look like a release followed by a new press. The drive edge
judges each frame at its own receive stamp instead. Real python-can virtual buses; the wall and
monotonic clocks are shifted together to stand for the stall (the virtual bus stamps on send).

A wall-clock step is a different thing: the stamps of the frames queued at the moment of the step
are off by the step, so the edge must not read their age as a gap.
"""

from __future__ import annotations

import time
import uuid

import can
import pytest

from supervisor.actuation.drive_bus import DriveBus
from supervisor.actuation.supervisor_frames import ResetFields, load_codec
from supervisor.config.can import CanConfig


def test_a_button_held_through_a_loop_stall_is_not_a_new_press() -> None:
    cfg = CanConfig()
    codec = load_codec(cfg)
    channel = f"reset-stall-{uuid.uuid4()}"
    panel = can.Bus(interface="virtual", channel=channel)
    stall = [0.0]
    drives = DriveBus(cfg, can.Bus(interface="virtual", channel=channel), codec,
                      wall_clock=lambda: time.time() + stall[0],
                      monotonic_clock=lambda: time.monotonic() + stall[0])  # fmt: skip

    def press(counter: int) -> None:
        frame = codec.encode_reset(ResetFields(True, counter))
        panel.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False))

    try:
        press(1)
        assert drives.read(10.0).reset_requested  # the press
        for counter in range(2, 12):  # still held; the frames queue while the loop is stuck
            press(counter)
        stall[0] = 4 * cfg.reset_release_timeout_s
        late = drives.read(10.0 + stall[0])
        assert not late.reset_requested
        assert drives.reset_refusals == {"held": 10}  # every queued frame judged as the same press
        assert drives.counters["wall_clock_steps"] == 0  # judged at their stamps, not as a step
    finally:
        panel.shutdown()
        drives.bus.shutdown()


@pytest.mark.parametrize("step_s", [-30.0, 3.0, 30.0, 3600.0])
def test_a_wall_clock_step_while_the_button_is_held_is_not_a_new_press(step_s: float) -> None:
    """An NTP step of the wall clock (which stamps the frames) must not split one held press in two.

    The panel bus keeps the stamps the test gives its frames (``preserve_timestamps``): they stand
    for the kernel's receive stamps, which come from the wall clock. One frame is stamped before
    the step and read after it, as a frame in the socket queue at the moment of the step would be.
    The loop clock (``now``) is monotonic and knows nothing of the step.
    """
    cfg = CanConfig()
    codec = load_codec(cfg)
    channel = f"reset-step-{uuid.uuid4()}"
    panel = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    shift = [0.0]

    def wall() -> float:
        return time.time() + shift[0]

    drives = DriveBus(cfg, can.Bus(interface="virtual", channel=channel), codec, wall_clock=wall)
    counter = iter(range(1, 10_000))

    def press() -> None:
        frame = codec.encode_reset(ResetFields(True, next(counter) % 256))
        panel.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                               is_extended_id=False, timestamp=wall()))  # fmt: skip

    accepted: list[float] = []
    now = 100.0
    try:
        for tick in range(500):  # 10 s at 50 Hz, the button held all along (a frame every tick)
            press()
            if tick == 100:
                shift[0] += step_s  # the step, while that frame waits in the queue
            if drives.read(now).reset_requested:
                accepted.append(now)
            now += 0.02
        assert accepted == [100.0]  # the first press only
        assert drives.reset_refusals.get("held", 0) == 499
        assert drives.counters["wall_clock_steps"] == 1
    finally:
        panel.shutdown()
        drives.bus.shutdown()
