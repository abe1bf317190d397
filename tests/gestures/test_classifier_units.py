"""The classifier's contract without the dev-set statistics: bad input, degenerate hands, params,
and a confidence that falls on ambiguous shapes (real landmark sets blended into each other)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from supervisor.gestures.classifier import ClassifierParams, classify_hand
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.vocabulary import Gesture

COMMANDS = {g for g in Gesture if g is not Gesture.UNKNOWN}


def _hand(image: Any = None, world: Any = None, **kw: Any) -> HandLandmarks:
    args: dict[str, Any] = {
        "image": np.full((21, 3), 0.5) if image is None else image,
        "world": np.zeros((21, 3)) if world is None else world,
        "handedness": "Left",
        "handedness_score": 0.9,
        "image_width": 640,
        "image_height": 480,
    }
    args.update(kw)
    return HandLandmarks(**args)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"image": np.zeros((20, 3))}, r"HandLandmarks.image: expected shape \(21, 3\)"),
        ({"world": np.zeros((21, 2))}, r"HandLandmarks.world: expected shape \(21, 3\)"),
        ({"image": np.full((21, 3), np.nan)}, "HandLandmarks.image: contains a non-finite value"),
        ({"handedness": "left"}, "HandLandmarks.handedness: expected 'Left' or 'Right'"),
        ({"handedness_score": 1.5}, "HandLandmarks.handedness_score"),
        ({"image_width": 0}, "HandLandmarks.image_width/image_height"),
    ],
)
def test_bad_landmarks_are_refused_with_the_field_named(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _hand(**kwargs)


def test_landmark_arrays_are_read_only_copies() -> None:
    source = np.full((21, 3), 0.5)
    hand = _hand(image=source)
    source[0, 0] = 0.9
    assert hand.image[0, 0] == 0.5
    with pytest.raises(ValueError, match="read-only"):
        hand.image[0, 0] = 0.1


def test_degenerate_hand_is_unknown_not_an_error() -> None:
    result = classify_hand(_hand())  # all 21 points on top of each other
    assert result.gesture is Gesture.UNKNOWN
    assert result.confidence == 0.0


@pytest.mark.models
@pytest.mark.data
def test_hand_too_small_to_judge_is_unknown(operator_hands: Any) -> None:
    sample, hand = next((s, h) for s, h in operator_hands if classify_hand(h).gesture is Gesture.OPEN_PALM)
    px3 = hand.image_px3
    centre = px3.mean(axis=0)
    palm = float(np.linalg.norm(hand.image_px[9] - hand.image_px[0]))
    shrink = 15.0 / palm  # a 15-pixel palm: below min_palm_px
    size = np.array([hand.image_width, hand.image_height, hand.image_width], dtype=np.float64)
    tiny = HandLandmarks(((px3 - centre) * shrink + centre) / size, hand.world, hand.handedness,
                         hand.handedness_score, hand.image_width, hand.image_height)
    assert classify_hand(tiny).gesture is Gesture.UNKNOWN, sample.file


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"min_score": 0.4}, "min_score"),
        ({"curl_width_deg": 0.0}, "curl_width_deg"),
        ({"finger_extended_below_deg": 130.0, "finger_folded_above_deg": 120.0},
         "finger_extended_below_deg"),
        ({"thumb_reach_folded": 0.7, "thumb_reach_extended": 0.6}, "thumb_reach_folded"),
        ({"pointing_index_straight_below_deg": 95.0}, "pointing_index_straight_below_deg"),
    ],
)
def test_inconsistent_params_are_refused(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=f"ClassifierParams.{field}"):
        ClassifierParams(**kwargs)


def _blend(a: HandLandmarks, b: HandLandmarks, t: float) -> HandLandmarks:
    size_a = np.array([a.image_width, a.image_height, a.image_width], dtype=np.float64)
    px3 = (1.0 - t) * a.image_px3 + t * b.image_px3
    return HandLandmarks(px3 / size_a, (1.0 - t) * a.world + t * b.world, a.handedness,
                         a.handedness_score, a.image_width, a.image_height)


def _confident(
    operator_hands: list[tuple[Any, HandLandmarks]], gesture: Gesture, width: int
) -> HandLandmarks:
    for _, hand in operator_hands:
        result = classify_hand(hand)
        if hand.image_width == width and result.gesture is gesture and result.confidence > 0.95:
            return hand
    raise AssertionError(f"no confident {gesture} at width {width}")


@pytest.mark.models
@pytest.mark.data
@pytest.mark.parametrize(
    ("start", "end"),
    [
        (Gesture.FIST, Gesture.OPEN_PALM),
        (Gesture.FIST, Gesture.THUMBS_UP),
        (Gesture.POINTING, Gesture.PEACE),
        (Gesture.PEACE, Gesture.OPEN_PALM),
        (Gesture.POINTING, Gesture.FIST),
    ],
)
def test_confidence_falls_where_a_shape_turns_into_another(
    operator_hands: Any, start: Gesture, end: Gesture
) -> None:
    # Morph one real hand into another: the answer may only change where it is unsure, and one
    # command never turns directly into another without an "unknown" stretch in between.
    a = _confident(operator_hands, start, 640)
    b = _confident(operator_hands, end, 640)
    results = [classify_hand(_blend(a, b, t)) for t in np.linspace(0.0, 1.0, 401)]
    assert results[0].gesture is start and results[-1].gesture is end
    for before, after in itertools.pairwise(results):
        if before.gesture is not after.gesture:
            assert before.confidence < 0.7 and after.confidence < 0.7, (before, after)
            assert Gesture.UNKNOWN in (before.gesture, after.gesture)
