"""How many received frames one tick may read: what the bus could have carried (pure).

A CAN bus carries at most ``bitrate / 47`` frames a second: 47 bits is the shortest frame there
is (a standard-id frame with no data, no stuff bits, with its interframe space), so at
500 kbit/s about 10 600/s, 212 in a 20 ms tick (about 160 of the usual 8-byte frames). More
frames than that in the socket since the last read did not come over the wire: something on
this computer injects them (on a virtual bus anything goes), and 2500 of them once cost 108 ms a
tick. So a read takes at most :func:`rx_budget` frames; finding more waiting than the bus could
carry is ``bus_error`` (the drive edge names it), and the rest waits for the next tick. After a
stall the budget grows with the time that passed, up to :data:`MAX_FRAMES_PER_READ`, and a
backlog past that is read over the next ticks (counted, not an error).
"""

from __future__ import annotations

import math

MIN_FRAME_BITS = 47
RX_SLACK_FRAMES = 64  # frames queued at a tick boundary, jitter of the read times
MAX_FRAMES_PER_READ = 500  # about 22 ms of work: a backlog never starves the tick


def bus_capacity(bitrate: int, elapsed_s: float) -> int:
    """Frames a ``bitrate`` bus can carry in ``elapsed_s`` (plus the slack)."""
    seconds = min(max(0.0, elapsed_s), 3600.0)  # inf: no rate to judge (the first read)
    return math.ceil(bitrate * seconds / MIN_FRAME_BITS) + RX_SLACK_FRAMES


def rx_budget(bitrate: int, elapsed_s: float) -> tuple[int, bool]:
    """(frames this read may take, whether that is the bus's capacity rather than the per-tick cap)."""
    capacity = bus_capacity(bitrate, elapsed_s)
    return (capacity, True) if capacity <= MAX_FRAMES_PER_READ else (MAX_FRAMES_PER_READ, False)
