"""JSON-ready views of perception results (``detect`` output, ``replay`` annotations).

Field names follow the ``detect`` contract: a hand is
``{"gesture", "confidence", "direction", "angle_deg", "handedness", "score", "bbox", "look"}``
(``look``: ``"first"``; ``"second"`` when the second look around a pose wrist found it,
``"zoom_out"`` when the look at the padded frame did, ``"close_up"`` when the landmark model on
the whole frame did, ``"far"`` when the hand landmarker on a tile of the frame did), a person
``{"distance_m", "uncertainty_m", "zone", "score", "bbox"}`` (bbox ``[x, y, w, h]`` in pixels).
"""

from __future__ import annotations

from supervisor.perception.hand_tracks import HandObservation
from supervisor.perception.pipeline import PerceptionResult, PersonReading


def _r(value: float | None, digits: int = 3) -> float | None:
    return None if value is None else round(float(value), digits)


def _box(box: tuple[float, float, float, float]) -> list[float]:
    return [round(v, 1) for v in box]


def hand_dict(hand: HandObservation) -> dict[str, object]:
    """One hand: this frame's classifier answer (smoothed evidence added when there is one)."""
    result = hand.result
    out: dict[str, object] = {
        "gesture": result.gesture.value,
        "confidence": _r(result.confidence),
        "direction": None if result.direction is None else result.direction.value,
        "angle_deg": _r(result.angle_deg, 1),
        "handedness": hand.landmarks.handedness,
        "score": _r(hand.landmarks.handedness_score),
        "bbox": _box(hand.bbox),
        "look": hand.look,
    }
    if hand.track_id is not None:
        out["track_id"] = hand.track_id
    if hand.filtered is not None:
        stable = hand.filtered.gesture
        out["filtered"] = {  # gesture null: not (yet) stable; the hand is new or ambiguous
            "gesture": None if stable is None else stable.value,
            "confidence": None if stable is None else _r(hand.filtered.confidence),
            "direction": None if hand.direction_smoothed is None else hand.direction_smoothed.value,
        }
    return out


def person_dict(person: PersonReading) -> dict[str, object]:
    """One person as measured in this frame (``distance_m`` null: not ranged)."""
    estimate = person.estimate
    return {
        "distance_m": None if estimate is None else _r(estimate.distance_m, 2),
        "uncertainty_m": None if estimate is None else _r(estimate.sigma_m, 2),
        "zone": None if person.zone is None else person.zone.value,
        "score": _r(person.score),
        "bbox": _box(person.bbox),
    }


def result_dict(result: PerceptionResult) -> dict[str, object]:
    """``{"hands": [...], "persons": [...]}``, hands in operator-rule order."""
    return {
        "hands": [hand_dict(h) for h in result.hands],
        "persons": [person_dict(p) for p in result.persons],
    }
