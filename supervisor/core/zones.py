"""Separation zones from configuration, and the speed scale they imply (pure safety policy).

It sits in the core, not in ``proximity/``: proximity measures how far people are, this module
decides what that distance allows.

The core calls exactly two things from here:

* :func:`separation_distances` once per config: the protective and warning radii;
* :func:`speed_scale` every tick with the nearest person's distance: the factor that
  multiplies every navigate twist. Use it rather than re-implementing the ramp.

With ``mode: iso_ts_15066`` the protective distance is the ISO/TS 15066 speed-and-separation
distance ``Sp = Sh + Sr + Ss + C + Zd + Zr`` (all from ``proximity.separation``); the warning
distance lies ``warning_margin_m`` beyond it. With ``mode: explicit`` both are taken as given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from supervisor.config.proximity import ProximityConfig, SeparationTerms, ZoneMode, separation_terms


@dataclass(frozen=True, slots=True)
class ZoneDistances:
    """Resolved zone radii in metres, measured from the camera.

    ``terms`` is the ISO/TS 15066 breakdown when the protective distance was computed, ``None``
    when it was given explicitly.
    """

    protective_m: float
    warning_m: float
    min_speed_scale: float
    mode: ZoneMode = ZoneMode.EXPLICIT
    terms: SeparationTerms | None = field(default=None)

    def describe(self) -> str:
        """One line for ``check-config``: the radii and, when computed, the terms."""
        head = (
            f"protective {self.protective_m:.2f} m, warning {self.warning_m:.2f} m "
            f"(speed scale {self.min_speed_scale:.2f}..1.00), {self.mode.value}"
        )
        t = self.terms
        if t is None:
            return head
        return (
            f"{head}: Sp = Sh {t.human_m:.2f} + Sr {t.robot_reaction_m:.2f} + Ss "
            f"{t.robot_stopping_m:.2f} + C {t.intrusion_m:.2f} + Zd {t.human_uncertainty_m:.2f} "
            f"+ Zr {t.robot_uncertainty_m:.2f} (Tr {t.reaction_time_s:.3f} s, Ts "
            f"{t.stopping_time_s:.3f} s)"
        )

    def as_dict(self) -> dict[str, object]:
        """Machine-readable form of :meth:`describe` (for JSON output)."""
        out: dict[str, object] = {
            "mode": self.mode.value,
            "protective_m": round(self.protective_m, 4),
            "warning_m": round(self.warning_m, 4),
            "min_speed_scale": self.min_speed_scale,
        }
        if self.terms is not None:
            t = self.terms
            out["terms"] = {
                "Tr_s": round(t.reaction_time_s, 4),
                "Ts_s": round(t.stopping_time_s, 4),
                "Sh_m": round(t.human_m, 4),
                "Sr_m": round(t.robot_reaction_m, 4),
                "Ss_m": round(t.robot_stopping_m, 4),
                "C_m": round(t.intrusion_m, 4),
                "Zd_m": round(t.human_uncertainty_m, 4),
                "Zr_m": round(t.robot_uncertainty_m, 4),
            }
        return out


def separation_distances(cfg: ProximityConfig) -> ZoneDistances:
    """The protective and warning distances the core enforces."""
    if cfg.mode is ZoneMode.EXPLICIT:
        return ZoneDistances(
            cfg.protective_distance_m, cfg.warning_distance_m, cfg.min_speed_scale, cfg.mode
        )
    terms = separation_terms(cfg.separation)
    protective = terms.total_m
    return ZoneDistances(
        protective, protective + cfg.warning_margin_m, cfg.min_speed_scale, cfg.mode, terms
    )


def speed_scale(distance_m: float | None, zones: ZoneDistances) -> float:
    """Speed factor for the nearest person at ``distance_m`` (``None``: nobody in view).

    1.0 at or beyond the warning distance, falling linearly to ``min_speed_scale`` at the
    protective distance, 0.0 inside it (the core stops there anyway).
    """
    if distance_m is None or distance_m >= zones.warning_m:
        return 1.0
    if distance_m <= zones.protective_m:
        return 0.0
    frac = (distance_m - zones.protective_m) / (zones.warning_m - zones.protective_m)
    return zones.min_speed_scale + (1.0 - zones.min_speed_scale) * frac


class Zone(StrEnum):
    """Which zone a distance falls in (``detect`` reports it per person)."""

    PROTECTIVE = "protective"  # stop
    WARNING = "warning"  # slowed down
    CLEAR = "clear"


def zone_of(distance_m: float, zones: ZoneDistances) -> Zone:
    """The zone of a person at ``distance_m`` (the protective boundary itself counts as inside)."""
    if distance_m <= zones.protective_m:
        return Zone.PROTECTIVE
    if distance_m < zones.warning_m:
        return Zone.WARNING
    return Zone.CLEAR
