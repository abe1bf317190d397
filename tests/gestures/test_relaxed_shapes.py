"""Ways people make the gestures that the classifier once missed, on the real photos.

- A thumbs up whose thumb tip or MCP the landmarker places a little off: the thumb's direction is
  taken over its whole length (CMC to tip), not its last two segments.

The photos go through the real pipeline (``sightings`` in conftest); the selection is by the
measured geometry, not by file name, so it holds for whatever photos show these shapes.
"""

from __future__ import annotations

from typing import Any

import pytest

from supervisor.gestures.classifier import DEFAULT_PARAMS, classify_hand
from supervisor.gestures.direction import angular_distance_deg
from supervisor.gestures.features import compute_features, image_angle_deg
from supervisor.gestures.landmarks import Landmark
from supervisor.vocabulary import Gesture

pytestmark = [pytest.mark.models, pytest.mark.data]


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
