"""Return-to-start controller for a differential base (pure).

Proportional and saturated: far from the start it turns towards it (on the spot when the
bearing error exceeds ``rotate_in_place_rad``) and drives at up to ``max_linear_mps``, scaled by
the cosine of the bearing error and slowing in proportion to the distance once closer than
``max_linear_mps / linear_gain`` (0.3 m by default); at the start position it turns to the start
heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from supervisor.config.control import HomeConfig
from supervisor.vocabulary import Pose2D, wrap_angle


@dataclass(frozen=True, slots=True)
class HomeStep:
    """The twist towards the start pose, or ``reached``."""

    linear: float
    angular: float
    reached: bool


def clamp(value: float, limit: float) -> float:
    """``value`` limited to ``[-limit, limit]``."""
    return max(-limit, min(limit, value))


def home_step(pose: Pose2D, start: Pose2D, cfg: HomeConfig) -> HomeStep:
    """The body-frame twist that brings ``pose`` back to ``start``."""
    distance = pose.distance_to(start)
    if distance <= cfg.position_tolerance_m:
        heading_error = wrap_angle(start.theta - pose.theta)
        if abs(heading_error) <= cfg.heading_tolerance_rad:
            return HomeStep(0.0, 0.0, reached=True)
        return HomeStep(0.0, clamp(cfg.angular_gain * heading_error, cfg.max_angular_radps), False)
    bearing = math.atan2(start.y - pose.y, start.x - pose.x)
    error = wrap_angle(bearing - pose.theta)
    angular = clamp(cfg.angular_gain * error, cfg.max_angular_radps)
    if abs(error) > cfg.rotate_in_place_rad:
        return HomeStep(0.0, angular, False)
    linear = min(cfg.max_linear_mps, cfg.linear_gain * distance) * math.cos(error)
    return HomeStep(linear, angular, False)
