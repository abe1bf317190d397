"""Which ResetRequest frames from the operator panel count as a reset. Pure (time is an argument).

A frame counts only when all of these hold, in this order:

1. it arrived on the configured panel id (the same payload on another id is refused);
2. its length and CRC are right;
3. its rolling counter advanced (by 1..127 modulo 256) since the last accepted frame, so a
   replayed or repeated frame is refused and does not update anything. A forged frame with a
   valid CRC and the counter advanced by 127 once made every genuine frame after it stale (the
   genuine panel locked out until its counter caught up): now :data:`RESYNC_FRAMES` stale
   frames whose counters follow each other one by one are a panel that lost sync, the filter
   takes the newest of them as the counter and judges it as usual, and the resynchronisation
   is counted (``resynced`` in the refusal counts, shown in ``status``). A forged jump costs the
   genuine panel two frames, not a lock-out; a forger gains nothing a forged next counter would
   not give it already (the counter is on the bus for anyone to read, see docs/security.md);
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

RESYNC_FRAMES = 3  # consecutive stale frames, each counter one more than the last, that resync


class ResetVerdict(StrEnum):
    """Outcome of offering one frame to the filter."""

    ACCEPTED = "accepted"
    RELEASED = "released"  # valid frame, button not pressed
    WRONG_ID = "wrong_id"
    MALFORMED = "malformed"
    BAD_CRC = "bad_crc"
    STALE_COUNTER = "stale_counter"
    HELD = "held"
    RESYNCED = "resynced"  # counted when the counter was taken from a stale run (never returned)


class ResetRequestFilter:
    """Turns ResetRequest frames into rising-edge reset requests."""

    def __init__(self, codec: SupervisorFrameCodec, release_timeout_s: float) -> None:
        self._codec = codec
        self._release_timeout_s = release_timeout_s
        self._last_counter: int | None = None
        self._held = False
        self._last_pressed_t = float("-inf")
        self._stale_run: tuple[int, int] | None = None  # (newest counter, length) of a 1-by-1 stale run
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
        stale = self._last_counter is not None and not 1 <= (counter - self._last_counter) % 256 <= 127
        if stale and not self._resynchronised(counter):
            return ResetVerdict.STALE_COUNTER
        self._stale_run = None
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

    def _resynchronised(self, counter: int) -> bool:
        """Whether ``counter`` (stale) completes a run of stale frames counting up one by one."""
        run = self._stale_run
        length = run[1] + 1 if run is not None and counter == (run[0] + 1) % 256 else 1
        self._stale_run = (counter, length)
        if length < RESYNC_FRAMES:
            return False
        self.refused[ResetVerdict.RESYNCED] += 1
        return True
