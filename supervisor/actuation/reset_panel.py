"""Which ResetRequest frames from the operator panel count as a reset. Pure (time is an argument).

A frame counts only when all of these hold, in this order:

1. it arrived on the configured panel id (the same payload on another id is refused);
2. its length and CRC are right;
3. its rolling counter advanced (by 1..127 modulo 256) since the last accepted frame, so a
   replayed or repeated frame is refused and does not update anything;
4. ``Pressed`` is set and the button was released before: the rising edge. A held button (more
   pressed frames) resets once. The button counts as released after a frame with ``Pressed``
   clear, or when no pressed frame came for ``reset_release_timeout_s``. Only a gap that was
   measured counts: a frame whose arrival time is unknown (``timing_known=False``, e.g. stamped
   before a wall-clock step) never releases the button by timeout, and time never runs
   backwards for the filter. When in doubt the button is still held: a missed reset costs a
   second press, an extra one would clear a latch nobody asked to clear.

The first valid frame after start establishes the counter; if it is pressed it is an edge (the
operator pressed the button to clear the boot latch).
"""

from __future__ import annotations

from collections import Counter
from enum import StrEnum

from supervisor.actuation.supervisor_frames import SupervisorFrameCodec


class ResetVerdict(StrEnum):
    """Outcome of offering one frame to the filter."""

    ACCEPTED = "accepted"
    RELEASED = "released"  # valid frame, button not pressed
    WRONG_ID = "wrong_id"
    MALFORMED = "malformed"
    BAD_CRC = "bad_crc"
    STALE_COUNTER = "stale_counter"
    HELD = "held"


class ResetRequestFilter:
    """Turns ResetRequest frames into rising-edge reset requests."""

    def __init__(self, codec: SupervisorFrameCodec, release_timeout_s: float) -> None:
        self._codec = codec
        self._release_timeout_s = release_timeout_s
        self._last_counter: int | None = None
        self._held = False
        self._last_pressed_t = float("-inf")
        self.refused: Counter[ResetVerdict] = Counter()

    def offer(
        self, arbitration_id: int, data: bytes, now: float, *, timing_known: bool = True
    ) -> ResetVerdict:
        """Judge one received frame that claims to be a ResetRequest, arrived at ``now``."""
        verdict = self._judge(arbitration_id, data, now, timing_known)
        if verdict not in (ResetVerdict.ACCEPTED, ResetVerdict.RELEASED):
            self.refused[verdict] += 1
        return verdict

    def _judge(self, arbitration_id: int, data: bytes, now: float, timing_known: bool) -> ResetVerdict:
        if arbitration_id != self._codec.reset_id:
            return ResetVerdict.WRONG_ID
        checked = self._codec.decode_reset(data)
        if checked is None:
            return ResetVerdict.MALFORMED
        if not checked.crc_ok:
            return ResetVerdict.BAD_CRC
        counter = checked.fields.counter
        if self._last_counter is not None and not 1 <= (counter - self._last_counter) % 256 <= 127:
            return ResetVerdict.STALE_COUNTER
        self._last_counter = counter
        now = max(now, self._last_pressed_t)
        if self._held and timing_known and now - self._last_pressed_t > self._release_timeout_s:
            self._held = False
        if not checked.fields.pressed:
            self._held = False
            return ResetVerdict.RELEASED
        self._last_pressed_t = now
        if self._held:
            return ResetVerdict.HELD
        self._held = True
        return ResetVerdict.ACCEPTED
