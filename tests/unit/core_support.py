"""Scripted-time driver for the decision core (PX4 ``FailsafeTester`` style).

Inputs persist between ticks like a scenario's; time advances only when a test says so. The
configuration is the real ``config/default.yaml`` with the zones pinned to explicit distances
so that the expected numbers do not move when the ISO/TS 15066 terms are tuned.
"""

from __future__ import annotations

from typing import Any

from supervisor.config.schema import SupervisorConfig
from supervisor.config.validation import deep_merge
from supervisor.core.engine import SupervisorCore
from supervisor.files.config_file import load_config
from supervisor.vocabulary import (
    Direction,
    Event,
    Fault,
    Gesture,
    HandEvidence,
    PersonEvidence,
    Pose2D,
    State,
    StepResult,
    TickInputs,
)

# explicit zones must still cover the ISO/TS 15066 distance of their separation terms: these
# describe a low-latency, hard-braking robot (its drives' quick stop too) whose Sp (1.17 m) fits
# the pinned 1.2 m
FAST_STOPPING_ROBOT: dict[str, Any] = {
    "pipeline_latency_s": 0.05, "robot_deceleration_mps2": 8.0, "human_uncertainty_m": 0.05,
    "robot_uncertainty_m": 0.0,
}
HARD_QUICK_STOP: dict[str, Any] = {"limits": {"quick_stop_deceleration_mps2": 8.0}}
PINNED_ZONES: dict[str, Any] = {
    "proximity": {"mode": "explicit", "protective_distance_m": 1.2, "warning_distance_m": 2.5,
                  "min_speed_scale": 0.2, "separation": FAST_STOPPING_ROBOT},
    "can": HARD_QUICK_STOP,
}
DT = 0.02  # 50 Hz control ticks
ORIGIN = Pose2D()


def make_config(overrides: dict[str, Any] | None = None) -> SupervisorConfig:
    """The default config with pinned zones and ``overrides`` merged on top."""
    return load_config(overrides=deep_merge(PINNED_ZONES, overrides or {}))


def pointing(direction: Direction = Direction.E, confidence: float = 0.95) -> HandEvidence:
    return HandEvidence(Gesture.POINTING, confidence, direction)


def hand(gesture: Gesture, confidence: float = 0.95) -> HandEvidence:
    return HandEvidence(gesture, confidence)


class Driver:
    """A core plus the inputs in force; ``tick`` advances time by one control period."""

    def __init__(self, config: SupervisorConfig | None = None, *, odometry: Pose2D | None = ORIGIN) -> None:
        self.config = config or make_config()
        self.core = SupervisorCore(self.config)
        self.t = 0.0
        self.hand: HandEvidence | None = None
        self.persons: tuple[PersonEvidence, ...] = ()
        self.faults: set[Fault] = set()
        self.odometry = odometry
        self.fresh = True  # False: evidence stops at the last fresh time
        self.evidence_t: float | None = None
        self.events: list[Event] = []
        self.last: StepResult | None = None

    def tick(self, *, reset: bool = False, remote_estop: bool = False, dt: float = DT) -> StepResult:
        if self.fresh:
            self.evidence_t = self.t
        inputs = TickInputs(
            evidence_t=self.evidence_t,
            hand=self.hand,
            persons=self.persons,
            faults=frozenset(self.faults),
            reset_requested=reset,
            odometry=self.odometry,
            remote_estop=remote_estop,
        )
        self.last = self.core.step(inputs, self.t)
        self.events.extend(self.last.events)
        self.t = round(self.t + dt, 9)
        return self.last

    def run(self, seconds: float) -> StepResult:
        """Tick for ``seconds`` (at least one tick); returns the last result."""
        result = self.tick()
        for _ in range(round(seconds / DT) - 1):
            result = self.tick()
        return result

    def reset(self) -> StepResult:
        """One reset pulse, then a tick without it (so the next reset is a new edge)."""
        result = self.tick(reset=True)
        self.tick()
        return result

    def person(self, distance_m: float | None) -> None:
        self.persons = () if distance_m is None else (PersonEvidence(distance_m),)

    @property
    def state(self) -> State:
        return self.core.state

    def kinds(self, kind: str) -> list[dict[str, object]]:
        return [e.as_dict() for e in self.events if e.kind == kind]


def started(config: SupervisorConfig | None = None) -> Driver:
    """A driver past the boot latch: reset accepted, in idle."""
    d = Driver(config)
    d.reset()
    assert d.state is State.IDLE
    return d


def executing(direction: Direction = Direction.E, config: SupervisorConfig | None = None) -> Driver:
    """A driver in executing, pointing ``direction`` (held through the hold time)."""
    d = started(config)
    d.hand = pointing(direction)
    d.run(d.config.gestures.pointing.hold_s + 2 * DT)
    assert d.state is State.EXECUTING
    return d
