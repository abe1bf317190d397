"""Differential-drive kinematics between body twists, wheel counts and odometry. Pure.

Units on the bus are encoder counts of the motor (position actual 0x6064, velocity actual
0x606C and target velocity 0x60FF in counts and counts/s). One wheel turn is
``gear_ratio * counts_per_turn`` counts and moves the wheel ``2 pi wheel_radius`` metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from supervisor.config.can import CanConfig
from supervisor.vocabulary import Pose2D

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1


@dataclass(frozen=True, slots=True)
class BaseGeometry:
    """The geometry of the base and its drive trains, taken from the ``can:`` section."""

    wheel_radius_m: float
    track_width_m: float
    gear_ratio: float
    counts_per_turn: int
    right_inverted: bool = False

    @classmethod
    def from_config(cls, cfg: CanConfig) -> BaseGeometry:
        return cls(
            cfg.wheel_radius_m, cfg.track_width_m, cfg.gear_ratio, cfg.counts_per_turn, cfg.right_inverted
        )

    @property
    def counts_per_metre(self) -> float:
        return self.gear_ratio * self.counts_per_turn / (2.0 * math.pi * self.wheel_radius_m)

    def wheel_velocities(self, linear: float, angular: float) -> tuple[int, int]:
        """Target velocities (counts/s, int32-saturated) of the left and right motors for a body twist."""
        half_track = self.track_width_m / 2.0
        left = (linear - angular * half_track) * self.counts_per_metre
        right = (linear + angular * half_track) * self.counts_per_metre
        if self.right_inverted:
            right = -right
        return _saturate(left), _saturate(right)

    def body_twist(self, left: int, right: int) -> tuple[float, float]:
        """The body twist (m/s, rad/s) of motor velocities (counts/s): ``wheel_velocities`` inverted."""
        left_mps = left / self.counts_per_metre
        right_mps = (-right if self.right_inverted else right) / self.counts_per_metre
        return (left_mps + right_mps) / 2.0, (right_mps - left_mps) / self.track_width_m

    def wheel_distance(self, counts_delta: int, *, right: bool) -> float:
        """Metres a wheel travelled for a change of its motor position."""
        sign = -1.0 if right and self.right_inverted else 1.0
        return sign * counts_delta / self.counts_per_metre


def _saturate(value: float) -> int:
    return max(INT32_MIN, min(INT32_MAX, round(value)))


def _int32_delta(new: int, old: int) -> int:
    """Difference of two int32 positions that survives the counter wrapping around."""
    return ((new - old + (1 << 31)) % (1 << 32)) - (1 << 31)


class Odometry:
    """Integrates the pose of the base from the two motors' position actual values.

    The first pair of positions defines the origin (``Pose2D()``). Value in, value out: no clock.
    """

    def __init__(self, geometry: BaseGeometry) -> None:
        self._geometry = geometry
        self._last: tuple[int, int] | None = None
        self._pose = Pose2D()

    @property
    def pose(self) -> Pose2D | None:
        """The integrated pose, or ``None`` until both wheel positions have been seen."""
        return self._pose if self._last is not None else None

    def update(self, left_counts: int, right_counts: int) -> Pose2D:
        """Advance the pose to these motor positions (the arc the two wheel distances describe)."""
        if self._last is None:
            self._last = (left_counts, right_counts)
            return self._pose
        g = self._geometry
        d_left = g.wheel_distance(_int32_delta(left_counts, self._last[0]), right=False)
        d_right = g.wheel_distance(_int32_delta(right_counts, self._last[1]), right=True)
        self._last = (left_counts, right_counts)
        self._pose = self._pose.moved((d_left + d_right) / 2.0, (d_right - d_left) / g.track_width_m)
        return self._pose
