"""Pointing sector with hysteresis, so a finger held near a sector border does not flicker.

The 8 sectors of :class:`~supervisor.vocabulary.Direction` are 45° wide, centred on E = 0°,
NE = 45°, N = 90°, ... (counter-clockwise from image right). Without hysteresis a finger at 22°
that jitters by a degree alternates between E and NE every frame. :class:`DirectionTracker` keeps
the current sector until the angle is more than ``22.5° + hysteresis_deg`` from its centre, i.e.
until it is clearly inside a neighbouring sector.

Pure and stateful: no clock, no I/O; one tracker per tracked hand.
"""

from __future__ import annotations

import math

from supervisor.vocabulary import Direction

SECTOR_HALF_WIDTH_DEG = 22.5


def angular_distance_deg(a: float, b: float) -> float:
    """Smallest absolute difference between two angles in degrees (0..180)."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


class DirectionTracker:
    """Pointing sector of one hand over successive frames, with hysteresis at sector borders."""

    def __init__(self, hysteresis_deg: float = 8.0) -> None:
        """Create a tracker with no current sector.

        Args:
            hysteresis_deg: how far (degrees) past a sector border the angle must go before the
                sector changes; 0 gives the plain :meth:`Direction.from_angle`.

        Raises:
            ValueError: when ``hysteresis_deg`` is not in [0, 22.5).
        """
        if not 0.0 <= hysteresis_deg < SECTOR_HALF_WIDTH_DEG:
            raise ValueError(
                f"DirectionTracker.hysteresis_deg: expected 0 <= value < 22.5, got {hysteresis_deg}"
            )
        self._hysteresis = hysteresis_deg
        self._current: Direction | None = None

    @property
    def current(self) -> Direction | None:
        """The sector last returned by :meth:`update`; ``None`` before the first or after reset."""
        return self._current

    def update(self, angle_deg: float) -> Direction:
        """Feed one pointing angle (CCW from image right) and get the sector to report.

        Raises:
            ValueError: when ``angle_deg`` is not finite.
        """
        if not math.isfinite(angle_deg):
            raise ValueError(f"DirectionTracker.update: angle must be finite, got {angle_deg}")
        current = self._current
        keep = SECTOR_HALF_WIDTH_DEG + self._hysteresis
        if current is None or angular_distance_deg(angle_deg, current.angle_deg) > keep:
            current = Direction.from_angle(angle_deg)
            self._current = current
        return current

    def reset(self) -> None:
        """Forget the current sector (the hand stopped pointing or was lost)."""
        self._current = None
