"""``gestures:`` section: the gesture map (which hand shape does what, how long it must be held).

Every recognised gesture has a binding (action, hold time, minimum confidence). ``unknown`` is
never mapped. ``pointing`` also maps each of the eight image directions to a body-frame twist or
to ``disabled``; every direction must be listed so that no direction moves the robot by accident.
A binding that gives only some keys keeps that gesture's own defaults for the others
(``open_palm: {min_confidence: 0.5}`` still e-stops at once).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, model_validator

from supervisor.config.base import StrictModel
from supervisor.vocabulary import Direction, Gesture, GestureAction

# An e-stop gesture takes effect as soon as the evidence is consistent: at most this hold time.
MAX_ESTOP_HOLD_S = 0.15

DISABLED: Literal["disabled"] = "disabled"


class Twist(StrictModel):
    """A body-frame velocity: forward positive, counter-clockwise positive."""

    linear: float = Field(default=0.0, ge=-5.0, le=5.0, description="Linear velocity, m/s.")
    angular: float = Field(default=0.0, ge=-10.0, le=10.0, description="Angular velocity, rad/s.")


def _twist_or_disabled(value: object) -> str | None:
    if isinstance(value, str):
        return "disabled" if value == DISABLED else None
    return "twist"


# Tagged union: a wrong value reports the errors of the branch it looks like, not of both.
DirectionBinding = Annotated[
    Annotated[Twist, Tag("twist")] | Annotated[Literal["disabled"], Tag("disabled")],
    Discriminator(
        _twist_or_disabled,
        custom_error_type="direction_binding",
        custom_error_message="expected a twist {linear, angular} or 'disabled'",
    ),
]


def _default_directions() -> dict[Direction, Twist | Literal["disabled"]]:
    return {
        Direction.N: Twist(linear=0.3, angular=0.0),
        Direction.NE: Twist(linear=0.2, angular=-0.4),
        Direction.E: Twist(linear=0.0, angular=-0.6),
        Direction.SE: DISABLED,
        Direction.S: DISABLED,
        Direction.SW: DISABLED,
        Direction.W: Twist(linear=0.0, angular=0.6),
        Direction.NW: Twist(linear=0.2, angular=0.4),
    }


class GestureBinding(StrictModel):
    """What one gesture does and how sure and how long it must be seen first."""

    action: GestureAction = Field(default=GestureAction.NONE, description="What the gesture does.")
    hold_s: float = Field(
        default=1.0, ge=0.0, le=10.0,
        description="The gesture must be held this long (at or above min_confidence) to act.",
    )
    min_confidence: float = Field(
        default=0.7, ge=0.0, le=1.0, description="Evidence below this confidence counts as no gesture."
    )

    @model_validator(mode="after")
    def _estop_is_prompt(self) -> GestureBinding:
        if self.action is GestureAction.ESTOP and self.hold_s > MAX_ESTOP_HOLD_S:
            raise ValueError(
                f"an estop gesture must act within {MAX_ESTOP_HOLD_S} s: hold_s is {self.hold_s}"
            )
        return self


class PlainBinding(GestureBinding):
    """A gesture without directions: it cannot navigate."""

    @model_validator(mode="after")
    def _cannot_navigate(self) -> PlainBinding:
        if self.action is GestureAction.NAVIGATE:
            raise ValueError("action 'navigate' needs pointing directions: only 'pointing' can navigate")
        return self


class PointingBinding(GestureBinding):
    """The pointing gesture: a binding plus a twist (or ``disabled``) for each direction."""

    directions: dict[Direction, DirectionBinding] = Field(
        default_factory=_default_directions,
        description="Twist per pointing direction (image terms, N = up), or 'disabled'.",
    )

    @model_validator(mode="after")
    def _every_direction_listed(self) -> PointingBinding:
        missing = [d.value for d in Direction if d not in self.directions]
        if missing:
            raise ValueError(
                f"direction(s) {', '.join(missing)} not mapped: give each a twist or 'disabled'"
            )
        return self

    def twist_for(self, direction: Direction | None) -> Twist | None:
        """The twist for ``direction``; None when it is disabled, unknown or not given."""
        if direction is None:
            return None
        binding = self.directions.get(direction)
        return binding if isinstance(binding, Twist) else None


class GesturesConfig(StrictModel):
    """``gestures:`` section: one binding per recognised gesture."""

    open_palm: PlainBinding = Field(
        default_factory=lambda: PlainBinding(action=GestureAction.ESTOP, hold_s=0.0, min_confidence=0.6),
        description="Open palm: latched emergency stop, no hold.",
    )
    fist: PlainBinding = Field(
        default_factory=lambda: PlainBinding(action=GestureAction.HOME, hold_s=1.0, min_confidence=0.7),
        description="Fist: return to the start pose.",
    )
    pointing: PointingBinding = Field(
        default_factory=lambda: PointingBinding(
            action=GestureAction.NAVIGATE, hold_s=1.0, min_confidence=0.7
        ),
        description="Pointing: navigate with the twist of the pointed direction.",
    )
    thumbs_up: PlainBinding = Field(
        default_factory=lambda: PlainBinding(action=GestureAction.RESET, hold_s=2.0, min_confidence=0.8),
        description="Thumbs up: request to clear a latched e-stop.",
    )
    peace: PlainBinding = Field(
        default_factory=lambda: PlainBinding(action=GestureAction.NONE, hold_s=1.0, min_confidence=0.7),
        description="Peace sign: recognised, does nothing by default.",
    )

    @model_validator(mode="before")
    @classmethod
    def _partial_bindings_keep_their_gesture_defaults(cls, data: Any) -> Any:
        # without this, `fist: {hold_s: 1.5}` would take GestureBinding's generic action `none`
        # and silently unmap the gesture (worse: an open palm that no longer stops)
        if not isinstance(data, dict):
            return data
        merged = dict(data)
        for name, field in cls.model_fields.items():
            given = data.get(name)
            if isinstance(given, dict) and field.default_factory is not None:
                own: GestureBinding = field.default_factory()  # type: ignore[call-arg]
                defaults = {k: getattr(own, k) for k in ("action", "hold_s", "min_confidence")}
                merged[name] = {**defaults, **given}
        return merged

    def binding(self, gesture: Gesture) -> GestureBinding | None:
        """The binding of ``gesture``; None for ``unknown``, which is never mapped."""
        if gesture is Gesture.UNKNOWN:
            return None
        binding: GestureBinding = getattr(self, gesture.value)
        return binding
