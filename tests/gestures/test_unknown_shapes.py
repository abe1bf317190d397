"""Hand shapes that are none of the five must never become a command.

The dev negatives include the close calls on purpose (OK sign, pinch, call-me, I-love-you,
three fingers, four fingers with the thumb folded, digits 0 and 3-9, thumbs down); each kind is
checked on its own. A real thumbs-up photo turned upside down is a thumbs-down, and turned
sideways it is a thumb pointing sideways: neither is a thumbs-up.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import pytest

from supervisor.gestures.classifier import classify_hand
from supervisor.vocabulary import Gesture

pytestmark = [pytest.mark.models, pytest.mark.data]

# The source subclass is the second "__" field of the file name.
NEGATIVE_KINDS = {
    "okay": "OK sign",
    "no": "pinch",
    "callme": "call me",
    "iloveyou": "I love you",
    "3-hand": "three fingers",
    "4-hand": "four fingers, thumb folded",
    "digit0": "O shape",
    "digit3": "thumb + index + middle",
    "digit4": "four fingers, thumb folded",
    "thumbs_down_in_thumbs_up_folder": "thumbs down",
}


def _kind(sample: Any) -> str:
    return str(sample.file.rsplit("/", 1)[-1].split("__")[1])


@pytest.mark.parametrize("kind", sorted(NEGATIVE_KINDS))
def test_negative_shape_is_never_a_command(operator_hands: Any, kind: str) -> None:
    hands = [(s, h) for s, h in operator_hands if s.label == "negative" and _kind(s) == kind]
    assert hands, f"no detected {NEGATIVE_KINDS[kind]} image in the dev set"
    results = [(s.file, classify_hand(h).gesture) for s, h in hands]
    assert all(g is Gesture.UNKNOWN for _, g in results), results


def test_other_negatives_are_never_a_command(operator_hands: Any) -> None:
    others = [
        (s.file, classify_hand(h).gesture)
        for s, h in operator_hands
        if s.label == "negative" and _kind(s) not in NEGATIVE_KINDS
    ]
    assert all(g is Gesture.UNKNOWN for _, g in others), others


@pytest.mark.parametrize("rotation", [90, 180, 270])
def test_thumbs_up_turned_away_from_up_is_not_thumbs_up(
    evaluation: ModuleType, rotated_thumbs_up: Any, rotation: int
) -> None:
    outcomes = [o for o in evaluation.classify_detections(rotated_thumbs_up) if o.rotation_deg == rotation]
    detected = [o for o in outcomes if o.result is not None]
    assert len(detected) >= 20
    wrong = [(o.sample.file, o.predicted) for o in detected if o.result.gesture is Gesture.THUMBS_UP]
    assert not wrong
    # Turned, the thumb is still out: not a fist either (that would be a "home" command).
    unknown = sum(o.result.gesture is Gesture.UNKNOWN for o in detected)
    assert unknown >= 0.9 * len(detected), [(o.sample.file, o.predicted) for o in detected]
