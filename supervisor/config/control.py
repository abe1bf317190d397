"""``control:`` section: timing and motion limits of the decision core and the homing controller."""

from __future__ import annotations

from pydantic import Field, ValidationInfo, field_validator

from supervisor.config.base import StrictModel


class HomeConfig(StrictModel):
    """Go-to-start-pose controller (proportional, saturated, rotate in place first)."""

    position_tolerance_m: float = Field(
        default=0.05, gt=0.0, le=1.0, description="Home is reached within this distance of the start."
    )
    heading_tolerance_rad: float = Field(
        default=0.1, gt=0.0, le=3.2,
        description="…and with the heading within this angle of the start heading.",
    )
    rotate_in_place_rad: float = Field(
        default=0.5, gt=0.0, le=3.2,
        description="Heading errors above this turn on the spot before driving towards the start.",
    )
    linear_gain: float = Field(default=1.0, gt=0.0, le=10.0, description="m/s per metre of distance.")
    angular_gain: float = Field(
        default=2.0, gt=0.0, le=20.0, description="rad/s per radian of heading error."
    )
    max_linear_mps: float = Field(default=0.3, gt=0.0, le=5.0, description="Linear speed limit while homing.")
    max_angular_radps: float = Field(
        default=0.8, gt=0.0, le=10.0, description="Angular speed limit while homing."
    )
    timeout_s: float = Field(
        default=60.0, gt=0.0, le=3600.0, description="Homing that takes longer stops (cause home_timeout)."
    )


class ControlConfig(StrictModel):
    """``control:`` section."""

    rate_hz: float = Field(
        default=50.0, ge=5.0, le=1000.0, description="Control tick rate the core is stepped at."
    )
    hand_lost_timeout_s: float = Field(
        default=0.3, gt=0.0, le=5.0,
        description="Executing stops when the commanding gesture has been missing this long.",
    )
    max_duration_s: float = Field(
        default=30.0, gt=0.0, le=3600.0,
        description="Executing stops after this long even if the gesture is still held.",
    )
    evidence_stale_timeout_s: float = Field(
        default=0.5, gt=0.0, le=10.0,
        description="Evidence older than this (or none at all) is stale: e-stop (stale_evidence).",
    )
    max_linear_mps: float = Field(
        default=0.5, gt=0.0, le=5.0, description="No command exceeds this linear speed (m/s)."
    )
    max_angular_radps: float = Field(
        default=1.5, gt=0.0, le=10.0, description="No command exceeds this angular speed (rad/s)."
    )
    home: HomeConfig = Field(default_factory=HomeConfig, description="Return-to-start controller.")

    @property
    def period_s(self) -> float:
        """One control tick in seconds."""
        return 1.0 / self.rate_hz

    @field_validator("hand_lost_timeout_s", "evidence_stale_timeout_s")
    @classmethod
    def _at_least_one_period(cls, value: float, info: ValidationInfo) -> float:
        rate = info.data.get("rate_hz")
        if rate is not None and value < 1.0 / rate:
            raise ValueError(
                f"{value} s is shorter than one control period ({1.0 / rate:.3f} s at rate_hz {rate:g})"
            )
        return value

    @field_validator("max_duration_s")
    @classmethod
    def _longer_than_hand_lost(cls, value: float, info: ValidationInfo) -> float:
        hand_lost = info.data.get("hand_lost_timeout_s")
        if hand_lost is not None and value <= hand_lost:
            raise ValueError(f"{value} s must be greater than hand_lost_timeout_s ({hand_lost} s)")
        return value

    @field_validator("home")
    @classmethod
    def _home_within_limits(cls, home: HomeConfig, info: ValidationInfo) -> HomeConfig:
        max_linear = info.data.get("max_linear_mps")
        max_angular = info.data.get("max_angular_radps")
        if max_linear is not None and home.max_linear_mps > max_linear:
            raise ValueError(
                f"max_linear_mps ({home.max_linear_mps}) exceeds control.max_linear_mps ({max_linear})"
            )
        if max_angular is not None and home.max_angular_radps > max_angular:
            raise ValueError(
                f"max_angular_radps ({home.max_angular_radps}) exceeds "
                f"control.max_angular_radps ({max_angular})"
            )
        return home


def twist_limit_errors(
    directions: dict[str, tuple[float, float] | None], control: ControlConfig
) -> list[tuple[tuple[str | int, ...], str, tuple[tuple[str | int, ...], ...]]]:
    """Cross-section check: every pointing twist lies within the control limits.

    Args:
        directions: direction name -> (linear, angular), None for a disabled direction.
        control: the validated ``control:`` section.

    Returns:
        (location below ``gestures.pointing.directions``, message, the limit's YAML path) per
        violation; empty when fine.
    """
    errors: list[tuple[tuple[str | int, ...], str, tuple[tuple[str | int, ...], ...]]] = []
    for name, twist in directions.items():
        if twist is None:
            continue
        linear, angular = twist
        if abs(linear) > control.max_linear_mps:
            limit = control.max_linear_mps
            errors.append(((name, "linear"), f"{linear} m/s exceeds control.max_linear_mps ({limit})",
                           (("control", "max_linear_mps"),)))  # fmt: skip
        if abs(angular) > control.max_angular_radps:
            limit = control.max_angular_radps
            errors.append(((name, "angular"), f"{angular} rad/s exceeds control.max_angular_radps ({limit})",
                           (("control", "max_angular_radps"),)))  # fmt: skip
    return errors
