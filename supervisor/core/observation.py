"""What the core makes of one tick's inputs before any rule or transition looks at them (pure).

Two small memories live here, both advanced with the injected ``now``:

* :class:`HoldTracker`: which mapped gesture is held (at or above its confidence) and since when;
* :class:`ZoneMemory`: whether someone was inside the protective zone when last seen, so that a
  person lost from view inside it keeps the robot stopped.

Tick-path: no allocation beyond a few small values, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

from supervisor.config.gestures import GestureBinding, GesturesConfig
from supervisor.core.zones import ZoneDistances, speed_limit, speed_scale
from supervisor.vocabulary import (
    Direction,
    Fault,
    Gesture,
    GestureAction,
    HandEvidence,
    elapsed,
)

# A zone is left only this far beyond its edge, so a person standing on the edge (with measurement
# noise) does not raise and clear the rule at frame rate.
ZONE_HYSTERESIS_M = 0.05


@dataclass(frozen=True, slots=True)
class Held:
    """A mapped gesture seen at or above its minimum confidence, continuously since ``since``."""

    gesture: Gesture
    binding: GestureBinding
    since: float
    direction: Direction | None
    confidence: float

    @property
    def action(self) -> GestureAction:
        return self.binding.action

    def hold_elapsed(self, now: float) -> bool:
        return elapsed(self.since, now, self.binding.hold_s)


class HoldTracker:
    """Tracks the continuously held, confidently seen, mapped gesture.

    A frame without a hand, with ``unknown``, or below the gesture's ``min_confidence`` ends the
    hold: the next sighting starts a new one. The pointing direction may change within a hold.
    """

    def __init__(self, gestures: GesturesConfig) -> None:
        self._gestures = gestures
        self._gesture: Gesture | None = None
        self._since = 0.0

    def use(self, gestures: GesturesConfig) -> None:
        """Judge from now on with another gesture map; a hold in progress keeps its start."""
        self._gestures = gestures

    def update(self, hand: HandEvidence | None, now: float) -> Held | None:
        """Advance with this tick's (fresh) hand, or None when no hand counts."""
        binding = None if hand is None else self._gestures.binding(hand.gesture)
        # written so that a NaN confidence counts as no gesture
        if hand is None or binding is None or not hand.confidence >= binding.min_confidence:
            self._gesture = None
            return None
        if hand.gesture is not self._gesture:
            self._gesture = hand.gesture
            self._since = now
        return Held(hand.gesture, binding, self._since, hand.direction, hand.confidence)


class ZoneMemory:
    """Whether someone is, or was when last seen, inside the protective zone.

    Persons are not told apart (track ids are not stable enough for safety): the memory clears
    when people are in view and every one of them is outside the zone, or, if
    ``lost_in_zone_timeout_s`` is set, when nobody has been in view that long.
    """

    def __init__(self, lost_timeout_s: float | None) -> None:
        self._lost_timeout_s = lost_timeout_s
        self._inside = False
        self._nobody_since: float | None = None

    def use(self, lost_timeout_s: float | None) -> None:
        """Another lost-in-zone timeout; what is remembered stays."""
        self._lost_timeout_s = lost_timeout_s

    @property
    def inside(self) -> bool:
        """The memory as it stands (used while the evidence is stale)."""
        return self._inside

    def update(self, nearest_m: float | None, protective_m: float, now: float) -> bool:
        """Advance with the nearest effective distance (None: nobody in view); True if inside."""
        if nearest_m is not None:
            self._nobody_since = None
            self._inside = nearest_m <= protective_m + (ZONE_HYSTERESIS_M if self._inside else 0.0)
            return self._inside
        if self._nobody_since is None:
            self._nobody_since = now
        timeout = self._lost_timeout_s
        if self._inside and timeout is not None and elapsed(self._nobody_since, now, timeout):
            self._inside = False
        return self._inside


@dataclass(frozen=True, slots=True)
class Observation:
    """One tick's inputs, interpreted. Rules are conditions over this value only."""

    now: float
    evidence_t: float | None  # capture time of the evidence the hand and persons come from
    evidence_fresh: bool
    faults: frozenset[Fault]
    held: Held | None  # the held mapped gesture (fresh evidence only)
    nearest_m: float | None  # nearest person's separation (zones.effective_separation); None: nobody
    in_protective_zone: bool  # inside now, or lost from view inside
    in_warning_zone: bool
    speed_scale: float  # for the fastest twist: 1.0 clear .. 0 inside the protective zone
    remote_estop: bool = False  # TickInputs.remote_estop
    speed_limit_mps: float | None = None  # SSM: fastest wheel speed allowed; None: no limit

    @property
    def estop_gesture(self) -> bool:
        held = self.held
        return held is not None and held.action is GestureAction.ESTOP and held.hold_elapsed(self.now)


def zone_flags(
    nearest_m: float | None, inside: bool, zones: ZoneDistances, was_warning: bool = False
) -> tuple[bool, float, float | None]:
    """(in warning zone, speed scale, SSM speed limit) for the nearest separation, the zone memory
    and last tick's flag.

    The speed scale and limit follow the distance exactly; only the warning flag has hysteresis.
    """
    if inside:
        return False, 0.0, (None if zones.ssm is None else 0.0)
    scale = speed_scale(nearest_m, zones)
    edge = zones.warning_m + (ZONE_HYSTERESIS_M if was_warning else 0.0)
    return nearest_m is not None and nearest_m < edge, scale, speed_limit(nearest_m, zones)
