"""Ways people make the gestures that the classifier once missed, on the real photos.

- Pointing and peace with the pinky half bent beside the folded ring finger (the ASL "D", whose
  folded fingers round onto the thumb): the pinky only has to be *not extended*, while the
  middle finger of pointing must still be folded (a half-bent middle finger is the "no" hand of
  the negatives, index out and middle half bent, which must stay ``unknown``).
- A thumbs up whose thumb tip or MCP the landmarker places a little off: the thumb's direction is
  taken over its whole length (CMC to tip), not its last two segments.

The photos go through the real pipeline (``sightings`` in conftest); the selection is by the
measured geometry, not by file name, so it holds for whatever photos show these shapes.
"""

from __future__ import annotations

from typing import Any

import pytest

from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.classifier import DEFAULT_PARAMS, classify_hand
from supervisor.gestures.direction import angular_distance_deg
from supervisor.gestures.features import compute_features, image_angle_deg
from supervisor.gestures.landmarks import Landmark
from supervisor.vocabulary import Direction, Gesture

pytestmark = [pytest.mark.models, pytest.mark.data]

_BAND = (DEFAULT_PARAMS.finger_extended_below_deg, DEFAULT_PARAMS.finger_folded_above_deg)
_PINKY, _MIDDLE = 3, 1


def _in_band(curl: float) -> bool:
    return _BAND[0] < curl < _BAND[1]


def test_pointing_and_peace_with_a_half_bent_pinky_are_read(operator_hands: Any) -> None:
    relaxed = []
    for sample, hand in operator_hands:
        if sample.label in ("pointing", "peace"):
            curls = compute_features(hand).shape.curl_deg
            if _in_band(curls[_PINKY]):
                relaxed.append((sample.file, sample.label, classify_hand(hand).gesture.value))
    assert len(relaxed) >= 2, relaxed  # measured 2: one pointing (ASL "D"), one peace
    assert all(label == read for _, label, read in relaxed), relaxed


def test_a_half_bent_pinky_turns_with_the_pointing_photo(sightings: list[Sighting]) -> None:
    # Every rotated view of a pointing photo whose pinky is half bent upright, read by sector.
    def half_bent_pinky(s: Sighting) -> bool:
        operator = s.operator()
        return operator is not None and _in_band(compute_features(operator[0]).shape.curl_deg[_PINKY])

    upright = {s.sample.file for s in sightings
               if s.rotation_deg == 0 and s.sample.label == "pointing" and half_bent_pinky(s)}
    views = [s for s in sightings if s.sample.file in upright and s.operator() is not None]
    assert len(views) >= 6, [s.sample.file for s in views]
    right = 0
    for s in views:
        operator = s.operator()
        assert operator is not None and s.sample.direction is not None
        result = classify_hand(operator[0], faces=s.faces)
        expected = Direction.from_angle(s.sample.direction.angle_deg + s.rotation_deg)
        right += result.gesture is Gesture.POINTING and result.direction is expected
    assert right >= 0.75 * len(views), (right, len(views))  # measured 8 of 8 views of mari__D__80


def test_a_half_bent_middle_finger_is_still_not_pointing(operator_hands: Any) -> None:
    # The pinky's leniency must not reach the middle finger: index out, middle half bent (the
    # "no" hands) stays unknown.
    half_middle = []
    for sample, hand in operator_hands:
        if sample.label == "negative":
            curls = compute_features(hand).shape.curl_deg
            if curls[0] < _BAND[0] and _in_band(curls[_MIDDLE]):
                half_middle.append((sample.file, classify_hand(hand).gesture.value))
    assert len(half_middle) >= 2, half_middle  # measured 4
    assert all(read == Gesture.UNKNOWN.value for _, read in half_middle), half_middle


def test_thumbs_up_direction_is_the_whole_thumb(operator_hands: Any) -> None:
    # Thumbs up whose last two thumb segments lean beyond the tolerance while the whole thumb
    # does not: the short baseline was a joint placed off, the hand is a thumbs up.
    tolerance = DEFAULT_PARAMS.thumb_up_tolerance_deg
    leaning = []
    for sample, hand in operator_hands:
        if sample.label == "thumbs_up":
            px = hand.image_px
            short = image_angle_deg(px[Landmark.THUMB_TIP] - px[Landmark.THUMB_MCP])
            if angular_distance_deg(short, 90.0) > tolerance:
                whole = compute_features(hand).thumb_angle_deg
                leaning.append((sample.file, angular_distance_deg(whole, 90.0),
                                classify_hand(hand).gesture.value))
    within = [row for row in leaning if row[1] <= tolerance - 5.0]
    assert len(within) >= 2, leaning  # measured 2
    assert all(read == Gesture.THUMBS_UP.value for _, _, read in within), leaning
