"""Separation zones from configuration (pure)."""

from __future__ import annotations

from dataclasses import dataclass

from supervisor.config.proximity import ProximityConfig


@dataclass(frozen=True, slots=True)
class ZoneDistances:
    """Resolved zone radii in metres, measured from the camera."""

    protective_m: float
    warning_m: float
    min_speed_scale: float


def separation_distances(cfg: ProximityConfig) -> ZoneDistances:
    """The protective and warning distances the core enforces."""
    return ZoneDistances(cfg.protective_distance_m, cfg.warning_distance_m, cfg.min_speed_scale)
