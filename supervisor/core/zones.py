"""Separation zones from configuration, and the speed scale they imply (pure safety policy).

It sits in the core, not in ``proximity/``: proximity measures how far people are, this module
decides what that distance allows.

The core calls three things from here:

* :func:`separation_distances` once per config: the protective and warning radii;
* :func:`effective_separation` every tick: the nearest person's measured distance less what its
  uncertainty and its age allow beyond the configured terms;
* :func:`speed_scale` every tick with that separation: the factor that multiplies every
  navigate twist. Use it rather than re-implementing the ramp.

With ``mode: iso_ts_15066`` (the default) this is speed and separation monitoring as ISO/TS
15066 5.5.4 means it: the protective separation distance at robot speed ``v`` is

    Sp(v) = vh (Tr + v/a) + v Tr + v² / (2a) + C + Zd + Zr

(``proximity.separation``; ``a`` the braking the base really applies when it slows: the smaller
of ``robot_deceleration_mps2`` and the controlled-stop ramp ``can.limits.stop_deceleration_mps2``).
The allowed speed is the largest ``v`` whose ``Sp(v)`` fits the separation measured, so the robot
slows continuously as a person nears. The protective distance is ``Sp(0)``: inside it the robot
could not stop before contact even from standstill, and a person there latches a protective
stop. Beyond ``Sp(robot_max_speed_mps)`` the speed is not limited; the warning distance lies
``warning_margin_m`` beyond that. With ``mode: explicit`` both radii are taken as given and the
speed falls linearly between them (``min_speed_scale``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from supervisor.config.drives import MotionLimits
from supervisor.config.proximity import (
    ProximityConfig,
    SeparationConfig,
    SeparationTerms,
    ZoneMode,
    separation_terms,
)
from supervisor.vocabulary import PersonEvidence

# a person's measured distance is taken this many standard deviations closer (97.7 %, one-sided);
# the configured Zd covers that much, only the excess is subtracted from the measurement
UNCERTAINTY_SIGMAS = 2.0


@dataclass(frozen=True, slots=True)
class Ssm:
    """The speed-and-separation terms the core evaluates each tick (``iso_ts_15066`` mode)."""

    human_speed_mps: float  # vh
    reaction_s: float  # Tr
    deceleration_mps2: float  # a: the braking the base applies when it slows
    constant_m: float  # C + Zd + Zr
    uncertainty_m: float  # Zd, the part of the constant that covers the measurement
    latency_s: float  # the pipeline latency inside Tr: evidence younger than this costs nothing more
    max_speed_mps: float

    def distance_at(self, speed_mps: float) -> float:
        """Sp(v): the protective separation distance at robot speed ``v``."""
        v, a = speed_mps, self.deceleration_mps2
        human = self.human_speed_mps * (self.reaction_s + v / a)
        return human + v * self.reaction_s + v * v / (2 * a) + self.constant_m

    def allowed_speed(self, separation_m: float) -> float:
        """The largest speed (0..max) whose protective separation distance fits ``separation_m``."""
        rest = separation_m - self.distance_at(0.0)
        if not rest > 0.0:  # NaN too
            return 0.0
        a = self.deceleration_mps2
        # Sp(v) - Sp(0) = v² / (2a) + v (Tr + vh / a): the positive root of that = rest
        quad, lin = 1.0 / (2 * a), self.reaction_s + self.human_speed_mps / a
        speed = (-lin + math.sqrt(lin * lin + 4 * quad * rest)) / (2 * quad)
        return min(self.max_speed_mps, speed)


def ssm_of(sep: SeparationConfig, limits: MotionLimits) -> Ssm:
    """The SSM terms for ``proximity.separation`` and the base's braking."""
    reaction = sep.pipeline_latency_s + sep.control_period_s + sep.bus_latency_s
    return Ssm(
        human_speed_mps=sep.human_speed_mps,
        reaction_s=reaction,
        deceleration_mps2=min(sep.robot_deceleration_mps2, limits.stop_deceleration_mps2),
        constant_m=sep.intrusion_distance_m + sep.human_uncertainty_m + sep.robot_uncertainty_m,
        uncertainty_m=sep.human_uncertainty_m,
        latency_s=sep.pipeline_latency_s,
        max_speed_mps=sep.robot_max_speed_mps,
    )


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
    ssm: Ssm | None = field(default=None)  # iso_ts_15066: the speed follows the separation

    @property
    def full_speed_m(self) -> float:
        """Beyond this separation the speed is not limited (explicit: the warning distance)."""
        return self.warning_m if self.ssm is None else self.ssm.distance_at(self.ssm.max_speed_mps)

    def describe(self) -> str:
        """One line for ``check-config``: the radii and, when computed, the terms."""
        ramp = (f"speed scale {self.min_speed_scale:.2f}..1.00" if self.ssm is None else
                f"speed limited below {self.full_speed_m:.2f} m")  # fmt: skip
        radii = f"protective {self.protective_m:.2f} m, warning {self.warning_m:.2f} m"
        head = f"{radii} ({ramp}), {self.mode.value}"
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


def separation_distances(cfg: ProximityConfig, limits: MotionLimits | None = None) -> ZoneDistances:
    """The protective and warning distances the core enforces.

    ``limits``: the base's ramps (``can.limits``); the core passes them so that the speed limit
    assumes the braking the base applies when it slows. ``None`` (a display without the rest of
    the config): ``robot_deceleration_mps2`` alone.
    """
    if cfg.mode is ZoneMode.EXPLICIT:
        return ZoneDistances(
            cfg.protective_distance_m, cfg.warning_distance_m, cfg.min_speed_scale, cfg.mode
        )
    ramp = MotionLimits(stop_deceleration_mps2=cfg.separation.robot_deceleration_mps2)
    ssm = ssm_of(cfg.separation, ramp if limits is None else limits)
    braking = {"robot_deceleration_mps2": ssm.deceleration_mps2}
    terms = separation_terms(cfg.separation.model_copy(update=braking))
    full = ssm.distance_at(ssm.max_speed_mps)
    return ZoneDistances(
        ssm.distance_at(0.0), full + cfg.warning_margin_m, cfg.min_speed_scale, cfg.mode, terms, ssm
    )


def effective_separation(
    persons: tuple[PersonEvidence, ...], age_s: float, zones: ZoneDistances
) -> float | None:
    """The nearest person's separation as the zones judge it (``None``: nobody in view).

    Explicit zones: the distance one standard deviation closer (as before SSM). SSM: the
    distance less the part of ``UNCERTAINTY_SIGMAS`` sigmas that the configured Zd does not
    cover, less the way a person walks (``vh``) in the time the measurement is older than the
    pipeline latency Tr already allows for. A distance that is not a finite number counts as 0 m.
    """
    if not persons:
        return None
    ssm = zones.ssm
    if ssm is None:
        return min(_finite(p.distance_m - abs(p.uncertainty_m)) for p in persons)
    late = max(0.0, age_s - ssm.latency_s) if math.isfinite(age_s) else math.inf
    walked = ssm.human_speed_mps * late

    def beyond_zd(p: PersonEvidence) -> float:
        return max(0.0, UNCERTAINTY_SIGMAS * abs(p.uncertainty_m) - ssm.uncertainty_m)

    return min(_finite(p.distance_m - beyond_zd(p) - walked) for p in persons)


def _finite(d: float) -> float:
    return max(0.0, d) if math.isfinite(d) else 0.0


def speed_limit(distance_m: float | None, zones: ZoneDistances) -> float | None:
    """SSM: the largest speed (m/s, at any wheel) allowed at this separation; ``None``: no limit
    (nobody in view, or explicit zones, which scale instead)."""
    if distance_m is None or zones.ssm is None:
        return None
    return zones.ssm.allowed_speed(distance_m)


def speed_scale(
    distance_m: float | None, zones: ZoneDistances, speed_mps: float | None = None
) -> float:
    """Speed factor for the nearest person at ``distance_m`` (``None``: nobody in view).

    SSM: the allowed speed over ``speed_mps`` (the fastest wheel of the twist to be scaled;
    ``None``: ``robot_max_speed_mps``), at most 1.0. Explicit zones: 1.0 at or beyond the warning
    distance, falling linearly to ``min_speed_scale`` at the protective distance, 0.0 inside it
    (the core stops there anyway).
    """
    if distance_m is None:
        return 1.0
    if zones.ssm is not None:
        limit = zones.ssm.allowed_speed(distance_m)
        speed = zones.ssm.max_speed_mps if speed_mps is None else speed_mps
        return 1.0 if speed <= limit else limit / speed
    if distance_m >= zones.warning_m:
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
