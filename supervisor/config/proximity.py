"""``proximity:`` section: separation zones around the robot (owner: proximity work)."""

from __future__ import annotations

from pydantic import Field, model_validator

from supervisor.config.base import StrictModel


class ProximityConfig(StrictModel):
    """Zones around the robot and how a proximity stop clears."""

    protective_distance_m: float = Field(
        default=1.2, gt=0.0, le=20.0, description="Inside this distance a person stops the robot."
    )
    warning_distance_m: float = Field(
        default=2.5, gt=0.0, le=30.0,
        description="Between the protective and this distance the speed scale falls linearly.",
    )
    min_speed_scale: float = Field(
        default=0.2, ge=0.0, le=1.0, description="Speed scale at the protective distance."
    )
    auto_clear_after_s: float | None = Field(
        default=None, ge=0.0, le=600.0,
        description="A proximity stop clears by itself after the zone was empty this long; "
        "null: it needs a reset like any other e-stop.",
    )
    lost_in_zone_timeout_s: float | None = Field(
        default=None, ge=0.0, le=600.0,
        description="A person lost from view inside the protective zone counts as still there "
        "until seen outside it, or (if set) until nobody was seen for this long.",
    )

    @model_validator(mode="after")
    def _warning_beyond_protective(self) -> ProximityConfig:
        if self.warning_distance_m <= self.protective_distance_m:
            raise ValueError(
                f"warning_distance_m ({self.warning_distance_m}) must be greater than "
                f"protective_distance_m ({self.protective_distance_m})"
            )
        return self
