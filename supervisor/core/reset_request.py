"""When a reset is requested: the rising edge of ``reset_requested``, or a reset gesture held (pure).

One request per hold: a thumbs-up kept up after its request does not request again until it is
released and held anew.
"""

from __future__ import annotations

from supervisor.core.observation import Held
from supervisor.vocabulary import GestureAction


class ResetRequests:
    """Edge detection for the two ways an operator asks for a reset."""

    def __init__(self) -> None:
        self._input = False  # last tick's reset_requested, for the rising edge
        self._gesture_since: float | None = None  # hold already used for a reset request

    def poll(self, reset_requested: bool, held: Held | None, now: float) -> str | None:
        """'request' or 'gesture' on the rising edge of a reset request, else None."""
        edge = reset_requested and not self._input
        self._input = reset_requested
        if edge:
            return "request"
        if held is None or held.action is not GestureAction.RESET or not held.hold_elapsed(now):
            return None
        if self._gesture_since == held.since:  # one request per hold
            return None
        self._gesture_since = held.since
        return "gesture"
