"""The learned shape checks and the hand-on-hand veto only ever take a motion gesture away.

On real MediaPipe hands of the development photos: a check turns a fist or a peace into
``unknown`` and nothing else (never makes a gesture, never touches stop), even a check that
refuses everything; two hands touching refuse each other's motion gestures, a second detection of
the same hand does not, and stop is never refused. The held-out worth of both is in
``test_recognition_policy.py``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from supervisor.evaluation.shape_training import fit_check
from supervisor.gestures.classifier import DEFAULT_PARAMS, classify_features, classify_hand, measure_hand
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.gestures.shape_check import NUMBERS_PER_SET, ShapeCheck
from supervisor.gestures.shape_check_weights import SHIPPED_CHECKS
from supervisor.vocabulary import Gesture

N = 2 * NUMBERS_PER_SET


def _moved(hand: HandLandmarks, dx_px: float, dy_px: float) -> HandLandmarks:
    shift = np.array([dx_px / hand.image_width, dy_px / hand.image_height, 0.0])
    return HandLandmarks(hand.image + shift, hand.world, hand.handedness, hand.handedness_score,
                         hand.image_width, hand.image_height)


def _first(operator_hands: Any, gesture: Gesture) -> HandLandmarks:
    for _, hand in operator_hands:
        result = classify_hand(hand)
        if result.gesture is gesture and result.confidence > 0.9:
            return hand
    raise AssertionError(f"no confident {gesture}")


@pytest.mark.models
@pytest.mark.data
def test_a_check_only_takes_a_fist_or_peace_away(operator_hands: Any) -> None:
    refuse_all = tuple(ShapeCheck(c.gesture, c.mean, c.scale, c.weights, -1e6) for c in SHIPPED_CHECKS)
    refused = 0
    for _, hand in operator_hands:
        rules = classify_hand(hand, replace(DEFAULT_PARAMS, shape_check_min=0.0))
        features = measure_hand(hand)
        if features is None:
            continue
        for checks in (SHIPPED_CHECKS, refuse_all):
            checked = classify_features(features, checks=checks)
            if checked.gesture is not rules.gesture:
                assert rules.gesture in (Gesture.FIST, Gesture.PEACE), (rules.gesture, checked.gesture)
                assert checked.gesture is Gesture.UNKNOWN
                refused += checks is refuse_all
    assert refused >= 100  # the refuse-everything check did refuse every fist and peace it saw


@pytest.mark.models
@pytest.mark.data
def test_two_hands_touching_command_no_motion(operator_hands: Any) -> None:
    pointing = _first(operator_hands, Gesture.POINTING)
    px = pointing.image_px
    palm = float(np.linalg.norm(px[9] - px[0]))
    width = float(px[:, 0].max() - px[:, 0].min())
    reach = px[8] - px[0]  # the copy's wrist 0.1 palm lengths beside this hand's index tip
    touching = _moved(pointing, float(reach[0]) + 0.1 * palm, float(reach[1]))
    apart = _moved(pointing, width + 2.0 * palm, 0.0)
    assert classify_hand(pointing, other_hands=[pointing, touching]).gesture is Gesture.UNKNOWN
    assert classify_hand(pointing, other_hands=[pointing, apart]).gesture is Gesture.POINTING
    same_again = _moved(pointing, 0.05 * palm, 0.0)  # a second look finding the same hand
    assert classify_hand(pointing, other_hands=[pointing, same_again]).gesture is Gesture.POINTING
    palm_hand = _first(operator_hands, Gesture.OPEN_PALM)
    beside = _moved(palm_hand, float(np.ptp(palm_hand.image_px[:, 0])) + 0.05 * palm, 0.0)
    assert classify_hand(palm_hand, other_hands=[beside]).gesture is Gesture.OPEN_PALM


def test_a_check_is_refused_when_malformed() -> None:
    with pytest.raises(ValueError, match="expected 88"):
        ShapeCheck(Gesture.FIST, (0.0,) * 3, (1.0,) * 3, (0.0,) * 3, 0.0)
    with pytest.raises(ValueError, match="scales must be > 0"):
        ShapeCheck(Gesture.FIST, (0.0,) * N, (0.0,) * N, (0.0,) * N, 0.0)
    with pytest.raises(ValueError, match="shape_check_min"):
        replace(DEFAULT_PARAMS, shape_check_min=1.0)


def test_training_separates_what_can_be_separated() -> None:
    rng = np.random.default_rng(7)
    positives = rng.normal(0.0, 1.0, (60, N))
    negatives = rng.normal(0.0, 1.0, (8, N))
    negatives[:, 5] += 4.0  # one number tells them apart; 8 against 60, as "O" hands against fists
    numbers = np.vstack([positives, negatives])
    labels = np.array([1.0] * 60 + [0.0] * 8)
    check = fit_check(Gesture.FIST, numbers, labels)
    assert all(check.probability(x) > 0.5 for x in positives)
    assert all(check.probability(x) < 0.5 for x in negatives)
    again = fit_check(Gesture.FIST, numbers, labels)
    assert again == check  # deterministic: the shipped weights are reproducible
