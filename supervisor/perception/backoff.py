"""The extra looks' back-off: after a look that found nothing, wait before the next one.

In a stream, a look that finds nothing would otherwise run on every frame: a wrist whose hand is
out of sight, a frame with nobody's hand in view. Time is the frames' capture time, so a replayed
or slowed stream backs off the same way; a ``wait_s`` of 0 (stills) never holds a look back.
"""

from __future__ import annotations

import math


class Backoff:
    """When the next look may run, after looks that found nothing."""

    def __init__(self, wait_s: float) -> None:
        self._wait_s = wait_s
        self._quiet_until = -math.inf

    def ready(self, t_capture: float) -> bool:
        """Whether a look may run on the frame captured at ``t_capture``."""
        return t_capture >= self._quiet_until

    def found_nothing(self, t_capture: float) -> None:
        """The look at ``t_capture`` found nothing: hold the next one back for the wait."""
        self._quiet_until = t_capture + self._wait_s
