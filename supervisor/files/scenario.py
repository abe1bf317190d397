"""Scenario files: the format, reading one, and the timeline of inputs it describes.

A scenario is a timeline of inputs; each step changes some of them and the rest persist::

    rate_hz: 30            # evidence frames per second
    duration: 10.0         # seconds simulated
    config: {}             # overrides deep-merged onto the config file
    steps:
      - t: 0.0
        reset: true                                   # one reset request at this time
      - t: 0.5
        hand: {gesture: pointing, direction: E, confidence: 0.95}
      - t: 3.5
        person: {distance_m: 0.6}                     # nearest person; null: nobody in view
      - t: 4.0
        persons: [{distance_m: 3.0}, {distance_m: 5.0, uncertainty_m: 0.3}]   # or everyone
      - t: 5.0
        fault: camera_stall                           # a fault name, a list of them, or null
      - t: 6.0
        frames: false                                 # the camera stops delivering (stale evidence)

:meth:`Scenario.inputs_at` gives the core's inputs at any time, so the daemon's scenario source
(:mod:`supervisor.runtime.sources`) and ``simulate`` (:func:`supervisor.simulation.run_scenario`)
read the same timeline. Loading reads a file (setup-path); the timeline is pure.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, model_validator

from supervisor.config.base import StrictModel
from supervisor.config.document import Origins
from supervisor.config.messages import located_messages, validate_model
from supervisor.errors import ConfigError
from supervisor.files.yaml_reader import load_yaml_with_lines
from supervisor.vocabulary import (
    Direction,
    Fault,
    Gesture,
    HandEvidence,
    PersonEvidence,
    Pose2D,
    TickInputs,
)

_EPS = 1e-9


# --- the file format ------------------------------------------------------------------------


class HandSpec(StrictModel):
    """The operator's hand in a scenario step."""

    gesture: Gesture = Field(description="Hand shape.")
    confidence: float = Field(default=0.95, ge=0.0, le=1.0, description="Classifier confidence.")
    direction: Direction | None = Field(default=None, description="Pointing direction.")
    angle_deg: float | None = Field(default=None, ge=-360.0, le=360.0, description="Pointing angle.")

    @model_validator(mode="after")
    def _direction_for_pointing(self) -> HandSpec:
        if self.gesture is Gesture.POINTING and self.direction is None:
            raise ValueError("a pointing hand needs a direction (N NE E SE S SW W NW)")
        return self

    def evidence(self) -> HandEvidence:
        return HandEvidence(self.gesture, self.confidence, self.direction, self.angle_deg)


class PersonSpec(StrictModel):
    """One person in view."""

    distance_m: float = Field(ge=0.0, le=100.0, description="Distance from the camera.")
    uncertainty_m: float = Field(default=0.0, ge=0.0, le=10.0, description="One standard deviation.")
    track_id: int | None = Field(default=None, ge=0, description="Tracker id.")

    def evidence(self) -> PersonEvidence:
        return PersonEvidence(self.distance_m, self.uncertainty_m, self.track_id)


def _as_list(value: object) -> object:
    return [value] if isinstance(value, str) else value


class StepSpec(StrictModel):
    """One step: only the keys given change the inputs."""

    t: float = Field(ge=0.0, le=86400.0, description="Time of the step, seconds.")
    reset: bool = Field(default=False, description="One reset request at this time.")
    hand: HandSpec | None = Field(default=None, description="Hand in view; null: none.")
    person: PersonSpec | None = Field(default=None, description="The one person in view; null: nobody.")
    persons: list[PersonSpec] | None = Field(default=None, description="Everyone in view.")
    fault: Annotated[list[Fault] | None, BeforeValidator(_as_list)] = Field(
        default=None, description="Active fault name(s); null: none."
    )
    frames: bool = Field(default=True, description="false: the camera stops delivering frames.")

    @model_validator(mode="after")
    def _one_person_key(self) -> StepSpec:
        if {"person", "persons"} <= self.model_fields_set:
            raise ValueError("give either person or persons, not both")
        return self


class ScenarioSpec(StrictModel):
    """A whole scenario file."""

    rate_hz: float = Field(default=30.0, gt=0.0, le=1000.0, description="Evidence frames per second.")
    duration: float = Field(gt=0.0, le=86400.0, description="Seconds simulated.")
    config: dict[str, Any] = Field(default_factory=dict, description="Config overrides.")
    steps: list[StepSpec] = Field(default_factory=list, description="The timeline.")


# --- the loaded timeline --------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Segment:
    """Inputs from ``t`` until the next segment."""

    t: float
    hand: HandEvidence | None = None
    persons: tuple[PersonEvidence, ...] = ()
    faults: frozenset[Fault] = frozenset()
    frames: bool = True


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: a piecewise-constant timeline of inputs."""

    source: str
    rate_hz: float
    duration: float
    segments: tuple[Segment, ...]
    resets: tuple[float, ...] = ()
    config: dict[str, Any] = field(default_factory=dict)
    config_origins: Origins = field(default_factory=dict)

    @cached_property
    def _times(self) -> list[float]:
        return [s.t for s in self.segments]

    def frame_times(self) -> Iterator[float]:
        """Every evidence frame time from 0 to ``duration`` inclusive."""
        for k in range(self.frame_index(self.duration) + 1):
            yield k / self.rate_hz

    def frame_index(self, t: float) -> int:
        """Index of the newest frame at or before ``t``."""
        return math.floor(t * self.rate_hz + _EPS)

    def segment_at(self, t: float) -> Segment:
        """The inputs in force at ``t``."""
        i = bisect.bisect_right(self._times, t + _EPS) - 1
        return self.segments[max(i, 0)]

    def inputs_at(self, t: float, odometry: Pose2D | None = None) -> TickInputs:
        """The core's inputs at time ``t`` (the newest frame's evidence, the faults at ``t``).

        A reset request is true for the ticks that see the first frame at or after the reset's
        time, so a poller faster than the frame rate sees one short pulse (the core takes its
        rising edge).
        """
        k = self.frame_index(t)
        frame_t: float | None = k / self.rate_hz
        seen = self.segment_at(k / self.rate_hz)
        if not seen.frames:
            frame_t = self._last_frame_before(seen)
            seen = self.segment_at(frame_t) if frame_t is not None else Segment(0.0)
        now = self.segment_at(t)
        reset = any(math.ceil(r * self.rate_hz - _EPS) == k for r in self.resets)
        return TickInputs(
            evidence_t=frame_t,
            hand=seen.hand,
            persons=seen.persons,
            faults=now.faults,
            reset_requested=reset,
            odometry=odometry,
        )

    def _last_frame_before(self, stalled: Segment) -> float | None:
        # frames stopped at the first frames-false segment of this run of them
        start = stalled
        for seg in reversed(self.segments[: self.segments.index(stalled)]):
            if seg.frames:
                break
            start = seg
        k = math.ceil(start.t * self.rate_hz - _EPS) - 1
        return k / self.rate_hz if k >= 0 else None


def load_scenario(path: Path | str) -> Scenario:
    """Read and validate a scenario file.

    Raises:
        ConfigError: the file is unusable; every message names file, line and YAML path.
    """
    doc = load_yaml_with_lines(path)
    origins = doc.origins()
    spec: ScenarioSpec = validate_model(ScenarioSpec, doc.data, origins, doc.source)
    problems: list[tuple[tuple[str | int, ...], str]] = []
    previous = 0.0
    for i, step in enumerate(spec.steps):
        if step.t < previous:
            problems.append((("steps", i, "t"), f"{step.t} is earlier than the step before ({previous})"))
        if step.t > spec.duration:
            problems.append((("steps", i, "t"), f"{step.t} is after the end (duration {spec.duration})"))
        previous = max(previous, step.t)
    if problems:
        raise ConfigError(located_messages(problems, origins, doc.source))
    return Scenario(
        source=doc.source,
        rate_hz=spec.rate_hz,
        duration=spec.duration,
        segments=_segments(spec.steps),
        resets=tuple(s.t for s in spec.steps if s.reset),
        config=spec.config,
        config_origins=doc.origins(("config",)),
    )


def _segments(steps: list[StepSpec]) -> tuple[Segment, ...]:
    current = Segment(0.0)
    out = [current]
    for step in steps:
        given = step.model_fields_set
        hand = current.hand
        if "hand" in given:
            hand = step.hand.evidence() if step.hand is not None else None
        persons = current.persons
        if "person" in given:
            persons = (step.person.evidence(),) if step.person is not None else ()
        if "persons" in given:
            persons = tuple(p.evidence() for p in step.persons or ())
        faults = current.faults
        if "fault" in given:
            faults = frozenset(step.fault or ())
        frames = step.frames if "frames" in given else current.frames
        current = Segment(step.t, hand, persons, faults, frames)
        if out[-1].t == step.t:
            out[-1] = current
        else:
            out.append(current)
    return tuple(out)


__all__ = ["Scenario", "Segment", "load_scenario"]
