"""Acceleration limiter between the core's twist and the wheel drives (as ros2_control's limiters). Pure.

From one tick to the next the linear and angular demand change by at most their limit times the
tick period: speeding up with ``max_*_acceleration``, slowing down (towards zero, and through
zero before reversing) with ``stop_deceleration_mps2`` for the linear part. ``dt`` is capped at
one nominal period, so a loop that stalls and skips ticks ramps more slowly, never in a jump.
Only a quick stop (:meth:`AccelerationLimiter.reset`) sets the demand to zero at once; the
drives then brake with their quick stop deceleration.

Because wheel speeds are linear in the twist, each wheel's demand changes by at most
``(a_linear + a_angular * track / 2) * period`` per tick (:func:`max_wheel_step`).
"""

from __future__ import annotations

from supervisor.config.drives import MotionLimits


def _towards(current: float, target: float, up: float, down: float) -> float:
    """One step from ``current`` to ``target``: at most ``up`` away from zero, ``down`` towards it."""
    if current != 0.0 and (target == 0.0 or (target > 0.0) != (current > 0.0) or abs(target) < abs(current)):
        goal = target if target != 0.0 and (target > 0.0) == (current > 0.0) else 0.0
        step = max(-down, min(down, goal - current))
        return current + step
    return current + max(-up, min(up, target - current))


class AccelerationLimiter:
    """The limited twist demand; call :meth:`step` once per tick."""

    def __init__(self, limits: MotionLimits, period_s: float) -> None:
        self._limits = limits
        self._period_s = period_s
        self.linear = 0.0
        self.angular = 0.0
        self._last_t: float | None = None

    @property
    def moving(self) -> bool:
        return self.linear != 0.0 or self.angular != 0.0

    def reset(self, now: float | None = None) -> None:
        """Quick stop: the demand is zero from now on."""
        self.linear = self.angular = 0.0
        self._last_t = now

    def step(self, linear: float, angular: float, now: float) -> tuple[float, float]:
        """The demand for this tick towards the core's ``(linear, angular)``."""
        dt = self._period_s if self._last_t is None else min(max(now - self._last_t, 0.0), self._period_s)
        self._last_t = now
        lim = self._limits
        self.linear = _towards(
            self.linear, linear, lim.max_linear_acceleration_mps2 * dt, lim.stop_deceleration_mps2 * dt
        )
        turn = lim.max_angular_acceleration_radps2 * dt
        self.angular = _towards(self.angular, angular, turn, turn)
        return self.linear, self.angular


def max_wheel_step(
    limits: MotionLimits, track_width_m: float, counts_per_metre: float, period_s: float
) -> float:
    """The largest change of one wheel's demand (counts/s) from one tick to the next."""
    linear = max(limits.max_linear_acceleration_mps2, limits.stop_deceleration_mps2)
    wheel = linear + limits.max_angular_acceleration_radps2 * track_width_m / 2.0
    return wheel * counts_per_metre * period_s
