"""Scoring labelled photos the way the safety policy weighs errors (pure: no I/O).

Every photo gets one :class:`Outcome`: its label and what the pipeline made of the operator hand
(the largest hand in view), ``no_hand`` when none was found. The figures, overall and per source:

- **missed stop**: a stop photo (``open_palm``) not read as ``open_palm``. Two rates: of the stop
  hands the detector found (the classifier's share) and of all stop photos (undetected counted).
- **false motion**: a negative photo read as a gesture that moves or resets the robot
  (``pointing``, ``fist``, ``thumbs_up``), of all negatives. Gesture photos read as a *different*
  motion gesture are counted too (``motion_confusions``), as they move the robot the wrong way.
- **false stop**: a negative read as ``open_palm``, of all negatives (an annoyance).
- accuracy (an undetected hand is wrong; a negative is right as ``unknown`` or ``no_hand``),
  per-class recall and the confusion matrix (rows: label, columns: prediction).
- rotated pointing: the right sector (``pointing`` and the expected direction), undetected wrong.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from supervisor.vocabulary import Direction, Gesture

NEGATIVE = "negative"
NO_HAND = "no_hand"
GESTURE_LABELS: tuple[str, ...] = tuple(g.value for g in Gesture if g is not Gesture.UNKNOWN)
LABELS: tuple[str, ...] = (*GESTURE_LABELS, NEGATIVE)
PREDICTIONS: tuple[str, ...] = (*(g.value for g in Gesture), NO_HAND)
STOP = Gesture.OPEN_PALM.value
#: Gestures that move the robot or reset it: reading one from another hand is false motion.
MOTION: frozenset[str] = frozenset(
    {Gesture.POINTING.value, Gesture.FIST.value, Gesture.THUMBS_UP.value}
)


@dataclass(frozen=True, slots=True)
class Sample:
    """One labelled photo: ``file`` relative to the manifest's folder."""

    file: str
    label: str  # one of LABELS
    source: str
    direction: Direction | None = None  # pointing only
    notes: str = ""


@dataclass(frozen=True, slots=True)
class Outcome:
    """What the pipeline made of one photo (at one rotation)."""

    sample: Sample
    predicted: str  # one of PREDICTIONS
    direction: Direction | None = None
    confidence: float = 0.0
    rotation_deg: int = 0
    look: str | None = None  # "first", "second", "zoom_out", "close_up" or "far": the operator hand's look

    @property
    def detected(self) -> bool:
        return self.predicted != NO_HAND

    @property
    def correct(self) -> bool:
        if self.sample.label == NEGATIVE:
            return self.predicted in (Gesture.UNKNOWN.value, NO_HAND)
        return self.predicted == self.sample.label

    @property
    def expected_direction(self) -> Direction | None:
        base = self.sample.direction
        return None if base is None else Direction.from_angle(base.angle_deg + self.rotation_deg)

    @property
    def right_sector(self) -> bool:
        return self.predicted == Gesture.POINTING.value and self.direction is self.expected_direction


def _rate(part: int, whole: int) -> float:
    return part / whole if whole else 0.0


@dataclass(frozen=True, slots=True)
class Rates:
    """The figures of one group of outcomes (a source, or all of them pooled)."""

    photos: int
    correct: int
    detected: int
    stop_photos: int
    stop_detected: int
    missed_stop: int  # stop photos not read as stop (undetected included)
    missed_stop_detected: int  # of those, the ones where a hand was found
    negatives: int
    false_motion: int
    false_stop: int
    motion_confusions: int  # gesture photos read as a different motion gesture
    recall: dict[str, tuple[int, int]]  # label -> (right, photos)
    confusion: dict[str, dict[str, int]]

    @property
    def accuracy(self) -> float:
        return _rate(self.correct, self.photos)

    @property
    def missed_stop_of_detected(self) -> float:
        return _rate(self.missed_stop_detected, self.stop_detected)

    @property
    def missed_stop_of_all(self) -> float:
        return _rate(self.missed_stop, self.stop_photos)

    @property
    def false_motion_rate(self) -> float:
        return _rate(self.false_motion, self.negatives)

    @property
    def false_stop_rate(self) -> float:
        return _rate(self.false_stop, self.negatives)

    def recall_of(self, label: str) -> float:
        right, photos = self.recall.get(label, (0, 0))
        return _rate(right, photos)

    def as_dict(self) -> dict[str, object]:
        return {
            "photos": self.photos,
            "accuracy": round(self.accuracy, 4),
            "detected": self.detected,
            "missed_stop": {
                "of_detected": round(self.missed_stop_of_detected, 4),
                "of_all": round(self.missed_stop_of_all, 4),
                "count": self.missed_stop,
                "count_detected": self.missed_stop_detected,
                "stop_photos": self.stop_photos,
                "stop_detected": self.stop_detected,
            },
            "false_motion": {"rate": round(self.false_motion_rate, 4), "count": self.false_motion,
                             "negatives": self.negatives},
            "false_stop": {"rate": round(self.false_stop_rate, 4), "count": self.false_stop,
                           "negatives": self.negatives},
            "motion_confusions": self.motion_confusions,
            "recall": {k: {"rate": round(self.recall_of(k), 4), "right": r, "photos": n}
                       for k, (r, n) in self.recall.items()},
            "confusion": self.confusion,
        }


def rates(outcomes: Iterable[Outcome]) -> Rates:
    """The figures of a group of outcomes."""
    rows = list(outcomes)
    confusion = {label: dict.fromkeys(PREDICTIONS, 0) for label in LABELS}
    for o in rows:
        confusion[o.sample.label][o.predicted] += 1
    stops = [o for o in rows if o.sample.label == STOP]
    negatives = [o for o in rows if o.sample.label == NEGATIVE]
    gestures = [o for o in rows if o.sample.label in GESTURE_LABELS]
    recall = {}
    for label in LABELS:
        of_label = [o for o in rows if o.sample.label == label]
        if of_label:
            recall[label] = (sum(o.correct for o in of_label), len(of_label))
    return Rates(
        photos=len(rows),
        correct=sum(o.correct for o in rows),
        detected=sum(o.detected for o in rows),
        stop_photos=len(stops),
        stop_detected=sum(o.detected for o in stops),
        missed_stop=sum(not o.correct for o in stops),
        missed_stop_detected=sum(o.detected and not o.correct for o in stops),
        negatives=len(negatives),
        false_motion=sum(o.predicted in MOTION for o in negatives),
        false_stop=sum(o.predicted == STOP for o in negatives),
        motion_confusions=sum(
            o.predicted in MOTION and o.predicted != o.sample.label for o in gestures
        ),
        recall=recall,
        confusion=confusion,
    )


@dataclass(frozen=True, slots=True)
class Report:
    """Figures overall and per source, the rotated-pointing figure and the worst files."""

    overall: Rates
    per_source: dict[str, Rates]
    rotated: Sequence[Outcome]  # rotated pointing photos (may be empty)
    errors: Sequence[Outcome]  # wrong outcomes, worst first

    @property
    def sector_rate(self) -> float:
        return _rate(sum(o.right_sector for o in self.rotated), len(self.rotated))

    def per_rotation(self) -> dict[int, tuple[int, int, int]]:
        """rotation -> (photos, detected, right sector)."""
        table: dict[int, tuple[int, int, int]] = {}
        for rotation in sorted({o.rotation_deg for o in self.rotated}):
            rows = [o for o in self.rotated if o.rotation_deg == rotation]
            table[rotation] = (len(rows), sum(o.detected for o in rows), sum(o.right_sector for o in rows))
        return table

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "overall": self.overall.as_dict(),
            "per_source": {k: v.as_dict() for k, v in self.per_source.items()},
            "worst": [_error_dict(o) for o in self.errors],
        }
        if self.rotated:
            out["rotated_pointing"] = {
                "photos": len(self.rotated),
                "detected": sum(o.detected for o in self.rotated),
                "right_sector": sum(o.right_sector for o in self.rotated),
                "sector_rate": round(self.sector_rate, 4),
                "per_rotation": {str(r): {"photos": n, "detected": d, "right_sector": h}
                                 for r, (n, d, h) in self.per_rotation().items()},
                "misses": [_error_dict(o) for o in self.rotated if not o.right_sector],
            }
        return out


def severity(outcome: Outcome) -> int:
    """How bad a wrong outcome is, by the policy: missed stop, false motion, false stop, other."""
    if outcome.sample.label == STOP and not outcome.correct:
        return 3
    if outcome.predicted in MOTION and outcome.predicted != outcome.sample.label:
        return 2
    if outcome.predicted == STOP and outcome.sample.label != STOP:
        return 1
    return 0


def look_gain(sample: Sample, read: str) -> int:
    """What a hand an extra look found on a frame without one is worth (choosing a look's
    parameters): +1 for a command gesture now read right, -5 for a negative now read as a motion
    gesture, -1 for one now read as stop."""
    if sample.label == NEGATIVE:
        return -5 if read in MOTION else -1 if read == STOP else 0
    return int(read == sample.label)


def report(outcomes: Iterable[Outcome], rotated: Iterable[Outcome] = ()) -> Report:
    """Score upright photos (``outcomes``) and rotated pointing photos (``rotated``)."""
    rows = list(outcomes)
    sources = sorted({o.sample.source for o in rows})
    errors = sorted((o for o in rows if not o.correct), key=lambda o: (-severity(o), -o.confidence))
    return Report(
        overall=rates(rows),
        per_source={s: rates(o for o in rows if o.sample.source == s) for s in sources},
        rotated=list(rotated),
        errors=errors,
    )


def _error_dict(o: Outcome) -> dict[str, object]:
    return {
        "file": o.sample.file,
        "source": o.sample.source,
        "label": o.sample.label,
        "predicted": o.predicted,
        "confidence": round(o.confidence, 3),
        "rotation_deg": o.rotation_deg,
        "direction": o.direction.value if o.direction else None,
        "expected_direction": e.value if (e := o.expected_direction) else None,
        "look": o.look,
        "notes": o.sample.notes,
    }
