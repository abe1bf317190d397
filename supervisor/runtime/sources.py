"""Evidence sources the loop can run from files: a scenario (the ``simulate`` format) and a
recorded evidence log. Both implement :class:`~supervisor.runtime.evidence.EvidenceSource`.

Both replay on the loop's clock: the file's time 0 is the loop time of the first ``poll``.

Evidence log format (JSON lines, one evidence frame per line; blank lines and lines starting
with ``#`` are skipped)::

    {"t": 0.033, "hand": {"gesture": "pointing", "confidence": 0.95, "direction": "E"},
     "persons": [{"distance_m": 2.4, "uncertainty_m": 0.2}], "faults": [], "reset": false}

``t`` (seconds, non-decreasing) is the capture time relative to the log's start; ``hand`` may be
``null`` or omitted; ``persons``, ``faults`` (names of :class:`~supervisor.vocabulary.Fault`)
and ``reset`` (one operator reset request at this frame) are optional.
:class:`EvidenceLogRecorder` (a loop observer) writes this format from any run.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from supervisor.errors import ConfigError, SourceError
from supervisor.files.scenario import Scenario, load_scenario
from supervisor.runtime.control_loop import TickRecord
from supervisor.runtime.evidence import EvidenceSource
from supervisor.vocabulary import Direction, EvidenceSample, Fault, Gesture, HandEvidence, PersonEvidence


@dataclass(frozen=True, slots=True)
class TimedSample:
    """One evidence frame at time ``t`` (seconds from the start of the file)."""

    t: float
    sample: EvidenceSample


class TimelineSource:
    """Replays a list of :class:`TimedSample` on the loop clock (base of both file sources).

    ``evidence_t`` of the sample returned at loop time ``now`` is the loop time at which the
    newest frame with ``t <= now - start`` was captured. A reset flag is returned once, on the
    first poll that passes its frame. ``finished`` once ``now - start >= duration``.
    """

    def __init__(self, frames: list[TimedSample], duration: float) -> None:
        self._frames = frames
        self._duration = duration
        self._next = 0
        self._start: float | None = None
        self._current = EvidenceSample(evidence_t=None)

    def poll(self, now: float) -> EvidenceSample:
        if self._start is None:
            self._start = now
        elapsed = now - self._start
        reset = False
        while self._next < len(self._frames) and self._frames[self._next].t <= elapsed + 1e-9:
            frame = self._frames[self._next]
            self._next += 1
            reset = reset or frame.sample.reset_requested
            s = frame.sample
            self._current = EvidenceSample(
                evidence_t=None if s.evidence_t is None else self._start + frame.t,
                hand=s.hand,
                persons=s.persons,
                faults=s.faults,
            )
        c = self._current
        return EvidenceSample(
            evidence_t=c.evidence_t,
            hand=c.hand,
            persons=c.persons,
            faults=c.faults,
            reset_requested=reset,
            finished=elapsed >= self._duration - 1e-9,
        )

    def close(self) -> None:
        """Nothing to release: the file was read at construction."""


# --- evidence log -----------------------------------------------------------------------------
def _parse_hand(value: Any) -> HandEvidence | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError("hand must be an object or null")
    unknown = set(value) - {"gesture", "confidence", "direction", "angle_deg", "handedness"}
    if unknown:
        raise ValueError(f"hand: unknown keys {sorted(unknown)}")
    try:
        gesture = Gesture(value["gesture"])
    except (KeyError, ValueError) as exc:
        raise ValueError(f"hand.gesture: expected one of {[g.value for g in Gesture]}") from exc
    confidence = float(value.get("confidence", 1.0))
    if not 0.0 <= confidence <= 1.0:
        raise ValueError(f"hand.confidence: {confidence} not in 0..1")
    direction = value.get("direction")
    try:
        parsed_direction = None if direction is None else Direction(direction)
    except ValueError as exc:
        raise ValueError(
            f"hand.direction: {direction!r} is not one of {[d.value for d in Direction]}"
        ) from exc
    angle = value.get("angle_deg")
    return HandEvidence(
        gesture,
        confidence,
        parsed_direction,
        None if angle is None else float(angle),
        value.get("handedness"),
    )


def _parse_person(value: Any) -> PersonEvidence:
    if not isinstance(value, dict) or "distance_m" not in value:
        raise ValueError("persons[]: each needs distance_m")
    distance = float(value["distance_m"])
    if not math.isfinite(distance) or distance < 0:
        raise ValueError(f"persons[].distance_m: {distance} is not a distance")
    track = value.get("track_id")
    return PersonEvidence(
        distance, float(value.get("uncertainty_m", 0.0)), None if track is None else int(track)
    )


def _parse_line(record: Any) -> TimedSample:
    if not isinstance(record, dict):
        raise ValueError("each line must be a JSON object")
    unknown = set(record) - {"t", "hand", "persons", "faults", "reset"}
    if unknown:
        raise ValueError(f"unknown keys {sorted(unknown)}")
    if "t" not in record:
        raise ValueError("missing t")
    t = float(record["t"])
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"t: {t} must be a non-negative number")
    try:
        faults = frozenset(Fault(f) for f in record.get("faults") or [])
    except ValueError as exc:
        raise ValueError(f"faults: expected names from {[f.value for f in Fault]}") from exc
    persons = tuple(_parse_person(p) for p in record.get("persons") or [])
    sample = EvidenceSample(
        evidence_t=t,
        hand=_parse_hand(record.get("hand")),
        persons=persons,
        faults=faults,
        reset_requested=bool(record.get("reset", False)),
    )
    return TimedSample(t, sample)


def read_evidence_log(path: Path) -> list[TimedSample]:
    """Parse an evidence log.

    Raises:
        SourceError: the file cannot be read, or a line is malformed (``file:line: message``).
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SourceError(f"{path}: cannot read evidence log: {exc}") from exc
    frames: list[TimedSample] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            frame = _parse_line(json.loads(line))
        except (ValueError, TypeError) as exc:  # json.JSONDecodeError is a ValueError
            raise SourceError(f"{path}:{lineno}: {exc}") from exc
        if frames and frame.t < frames[-1].t:
            raise SourceError(f"{path}:{lineno}: t {frame.t} goes back in time (previous {frames[-1].t})")
        frames.append(frame)
    if not frames:
        raise SourceError(f"{path}: evidence log has no frames")
    return frames


class EvidenceLogSource(TimelineSource):
    """Replays a recorded evidence log (see the module docstring); finished after its last frame."""

    def __init__(self, path: Path, *, tail_s: float = 0.0) -> None:
        frames = read_evidence_log(path)
        super().__init__(frames, frames[-1].t + tail_s)


class EvidenceLogRecorder:
    """Loop observer that writes each new evidence frame of a run as an evidence log line."""

    def __init__(self, path: Path) -> None:
        self._file: IO[str] = path.open("w", encoding="utf-8")
        self._last_t: float | None = None
        self._t0: float | None = None

    def on_tick(self, record: TickRecord) -> None:
        s = record.sample
        if s.evidence_t is None or (s.evidence_t == self._last_t and not s.reset_requested):
            return
        if self._t0 is None:
            self._t0 = s.evidence_t
        self._last_t = s.evidence_t
        line: dict[str, object] = {"t": round(s.evidence_t - self._t0, 6)}
        if s.hand is not None:
            hand = {"gesture": s.hand.gesture.value, "confidence": s.hand.confidence}
            if s.hand.direction is not None:
                hand["direction"] = s.hand.direction.value
            line["hand"] = hand
        if s.persons:
            line["persons"] = [
                {"distance_m": p.distance_m, "uncertainty_m": p.uncertainty_m} for p in s.persons
            ]
        if s.faults:
            line["faults"] = sorted(f.value for f in s.faults)
        if s.reset_requested:
            line["reset"] = True
        self._file.write(json.dumps(line) + "\n")

    def close(self) -> None:
        self._file.close()


# --- scenario ---------------------------------------------------------------------------------
class ScenarioSource:
    """Replays a scenario file's inputs (``supervisor.files.scenario`` format) on the loop clock.

    The scenario's own timeline (:meth:`Scenario.inputs_at`) decides hand, persons, faults,
    stalled frames and reset pulses, so ``run --source scenario:`` and ``simulate`` read the
    same file the same way; only the tick rate differs (the loop's, not the evidence rate).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._start: float | None = None
        # each reset is delivered once, on the first poll that sees the evidence frame at or after
        # its time, so a tick that comes late (overrun) cannot miss the pulse
        rate = scenario.rate_hz
        self._resets = sorted(math.ceil(r * rate - 1e-9) / rate for r in scenario.resets)

    @classmethod
    def from_file(cls, path: Path) -> ScenarioSource:
        """Load a scenario file.

        Raises:
            SourceError: the file is missing or invalid (every message names file, line, path).
        """
        try:
            return cls(load_scenario(path))
        except ConfigError as exc:
            raise SourceError("\n".join(exc.errors)) from exc

    def poll(self, now: float) -> EvidenceSample:
        if self._start is None:
            self._start = now
        elapsed = now - self._start
        inputs = self.scenario.inputs_at(elapsed)
        reset = False
        while self._resets and self._resets[0] <= elapsed + 1e-9:
            self._resets.pop(0)
            reset = True
        return EvidenceSample(
            evidence_t=None if inputs.evidence_t is None else self._start + inputs.evidence_t,
            hand=inputs.hand,
            persons=inputs.persons,
            faults=inputs.faults,
            reset_requested=reset,
            finished=elapsed >= self.scenario.duration - 1e-9,
        )

    def close(self) -> None:
        """Nothing to release: the file was read at construction."""


def open_source(spec: str) -> EvidenceSource:
    """Open ``scenario:PATH`` or ``evidence-log:PATH``.

    Raises:
        SourceError: unknown kind, missing or malformed file.
    """
    kind, sep, path = spec.partition(":")
    if not sep or not path:
        raise SourceError(f"source {spec!r}: expected scenario:PATH or evidence-log:PATH")
    if kind == "evidence-log":
        return EvidenceLogSource(Path(path))
    if kind == "scenario":
        return ScenarioSource.from_file(Path(path))
    raise SourceError(f"source {spec!r}: unknown kind {kind!r} (expected scenario or evidence-log)")
