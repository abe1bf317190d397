"""A reset button held through a loop stall must stay one press.

The panel keeps sending ``Pressed`` frames while the button is held. If the loop stalls for longer
than ``reset_release_timeout_s``, those frames wait in the socket queue; judged at the tick that
finally reads them, the gap would look like a release followed by a new press. The drive edge
judges each frame at its own receive stamp instead. Real python-can virtual buses; the wall clock
is shifted to stand for the stall, since a test cannot stamp frames itself.
"""

from __future__ import annotations

import time
import uuid

import can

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
                      wall_clock=lambda: time.time() + stall[0])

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
    finally:
        panel.shutdown()
        drives.bus.shutdown()
