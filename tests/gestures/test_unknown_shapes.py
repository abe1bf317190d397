"""Hand shapes that are not a motion gesture must never become one (real photos of both sets).

The negatives include the close calls on purpose (OK sign, pinch, call-me, I-love-you, three,
four with the thumb folded, L shape, digits 0 and 3-9, thumbs down); each kind is checked on its
own. The stop hand is checked the way people make it (fingers together, thumb alongside). Real
hands are also moved into the positions the photos lack: a thumbs-up turned sideways or upside
down, an index turned to aim at the lens, a finger put on a face.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from supervisor.evaluation.scoring import Sample
from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.classifier import MOTION_GESTURES, classify_hand
from supervisor.gestures.face import FaceZone
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.vocabulary import Gesture

pytestmark = [pytest.mark.models, pytest.mark.data]

# ../shared/data: the source subclass (second "__" field of the file name); data-extra: notes.
DEV_KINDS = {"okay": "ok_sign", "no": "pinch", "callme": "call_me", "iloveyou": "ily_sign",
             "3-hand": "three", "4-hand": "four", "digit0": "o_shape", "digit3": "three",
             "digit4": "four", "thumbs_down_in_thumbs_up_folder": "thumbs_down"}
KINDS = ("ok_sign", "pinch", "call_me", "ily_sign", "three", "four", "thumbs_down", "L_shape", "pinky")


def kind_of(sample: Sample) -> str:
    if sample.notes:
        return sample.notes.split(";")[0]
    return DEV_KINDS.get(sample.file.rsplit("/", 1)[-1].split("__")[1], "other")


def _negatives(operator_hands: Any, kind: str) -> list[tuple[str, Gesture]]:
    return [(s.file, classify_hand(h).gesture) for s, h in operator_hands
            if s.label == "negative" and kind_of(s) == kind]


@pytest.mark.parametrize("kind", KINDS)
def test_negative_shape_is_never_a_motion_gesture(operator_hands: Any, kind: str) -> None:
    results = _negatives(operator_hands, kind)
    assert len(results) >= 2, f"too few detected {kind} photos"
    assert not [r for r in results if r[1] in MOTION_GESTURES], results


def test_other_negatives_are_never_a_motion_gesture(upright: list[Sighting]) -> None:
    others = [(s.sample.file, classify_hand(op[0]).gesture, op[1]) for s in upright
              if s.sample.label == "negative" and kind_of(s.sample) not in KINDS and (op := s.operator())]
    assert others
    motion = [r for r in others if r[1] in MOTION_GESTURES]
    # Known cost of the zoom-out look (docs/recognition.md): one "O" hand (digit 0) no other look finds a hand
    # in reads as a fist from the padded frame. Hands the other looks find: never.
    assert not [r for r in motion if r[2] != "zoom_out"], motion
    assert len(motion) <= 1, motion


@pytest.mark.parametrize("kind", ["thumbs_down", "pinch"])
def test_thumbs_down_and_pinch_are_not_a_fist(operator_hands: Any, kind: str) -> None:
    results = _negatives(operator_hands, kind)
    assert all(g is Gesture.UNKNOWN for _, g in results), results


def test_a_four_is_rarely_a_stop(operator_hands: Any) -> None:
    # The policy lets a four count as stop (a false stop is only an annoyance); measured: none.
    results = _negatives(operator_hands, "four")
    assert len(results) >= 10
    assert sum(g is Gesture.OPEN_PALM for _, g in results) <= 0.25 * len(results), results


def test_fingers_together_stop_is_a_stop(operator_hands: Any) -> None:
    together = [(s.file, classify_hand(h).gesture) for s, h in operator_hands
                if s.label == "open_palm" and "together" in s.notes]
    assert len(together) >= 4
    assert all(g is Gesture.OPEN_PALM for _, g in together), together


def test_thumbs_up_turned_sideways_or_down_is_not_thumbs_up(rotated_thumbs_up: list[Sighting]) -> None:
    found = [(s, op[0]) for s in rotated_thumbs_up if (op := s.operator()) is not None]
    assert len(found) >= 60
    results = [(s.sample.file, s.rotation_deg, classify_hand(h).gesture) for s, h in found]
    assert not [r for r in results if r[2] is Gesture.THUMBS_UP], results
    # Turned, the thumb is still out: not a fist either (that would be a "home" command).
    unknown = sum(g is Gesture.UNKNOWN for *_, g in results)
    assert unknown >= 0.9 * len(results), results


def _confident(operator_hands: Any, gesture: Gesture) -> list[HandLandmarks]:
    return [h for _, h in operator_hands
            if (r := classify_hand(h)).gesture is gesture and r.confidence > 0.9]


def _aimed_at_the_lens(hand: HandLandmarks) -> HandLandmarks:
    """The same hand with its index turned (rigidly, in 3D, about the MCP) to point at the camera."""
    px3 = hand.image_px3
    mcp = px3[Landmark.INDEX_MCP]
    index = [Landmark.INDEX_PIP, Landmark.INDEX_DIP, Landmark.INDEX_TIP]
    lengths = np.cumsum([np.linalg.norm(px3[j] - px3[i]) for i, j in
                         zip([Landmark.INDEX_MCP, *index[:-1]], index, strict=True)])
    moved = px3.copy()
    toward_camera = np.array([0.05, 0.05, -1.0]) / np.linalg.norm([0.05, 0.05, -1.0])
    for joint, length in zip(index, lengths, strict=True):
        moved[joint] = mcp + toward_camera * length
    size = np.array([hand.image_width, hand.image_height, hand.image_width], dtype=np.float64)
    return HandLandmarks(moved / size, hand.world, hand.handedness, hand.handedness_score,
                         hand.image_width, hand.image_height)


def test_index_aimed_at_the_lens_has_no_direction(operator_hands: Any) -> None:
    hands = _confident(operator_hands, Gesture.POINTING)
    assert len(hands) >= 20
    aimed = [classify_hand(_aimed_at_the_lens(h)) for h in hands]
    assert all(r.gesture is not Gesture.POINTING and r.direction is None for r in aimed)


def _face_at(hand: HandLandmarks, point: Landmark | None, offset_face_widths: float = 0.0) -> FaceZone:
    """A face whose mouth is at ``point`` of the hand (``None``: the hand's centre), plus an
    offset, as wide as 1.5 palms (a hand at the face's depth)."""
    px3 = hand.image_px3
    width = 1.5 * float(np.linalg.norm(px3[Landmark.MIDDLE_MCP] - px3[Landmark.WRIST]))
    x, y = hand.image_px.mean(axis=0) if point is None else hand.image_px[point]
    return FaceZone((float(x) + offset_face_widths * width, float(y)), width)


def test_a_finger_on_the_lips_is_not_pointing(operator_hands: Any) -> None:
    hands = _confident(operator_hands, Gesture.POINTING)
    shushing = [classify_hand(h, faces=[_face_at(h, Landmark.INDEX_TIP)]).gesture for h in hands]
    assert all(g is Gesture.UNKNOWN for g in shushing), shushing
    # The same hands beside a face two face widths away point as before.
    apart = [classify_hand(h, faces=[_face_at(h, Landmark.INDEX_TIP, 2.0)]).gesture for h in hands]
    assert all(g is Gesture.POINTING for g in apart), apart


@pytest.mark.parametrize("gesture", [Gesture.FIST, Gesture.THUMBS_UP])
def test_a_hand_on_the_mouth_is_no_motion_gesture(operator_hands: Any, gesture: Gesture) -> None:
    hands = _confident(operator_hands, gesture)
    assert hands
    on_face = [classify_hand(h, faces=[_face_at(h, None)]).gesture for h in hands]
    assert all(g is Gesture.UNKNOWN for g in on_face), on_face


def test_a_stop_on_the_face_is_still_a_stop(operator_hands: Any) -> None:
    hands = _confident(operator_hands, Gesture.OPEN_PALM)
    on_face = [classify_hand(h, faces=[_face_at(h, None)]).gesture for h in hands]
    assert all(g is Gesture.OPEN_PALM for g in on_face)


def test_a_face_far_nearer_the_camera_than_the_hand_does_not_veto(operator_hands: Any) -> None:
    # A "face" three times too small for the hand (the pose model sees one in a close-up of a
    # hand) is not a face the hand can touch.
    hand = _confident(operator_hands, Gesture.POINTING)[0]
    px3 = hand.image_px3
    tip = hand.image_px[Landmark.INDEX_TIP]
    tiny = FaceZone((float(tip[0]), float(tip[1])),
                    0.3 * float(np.linalg.norm(px3[Landmark.MIDDLE_MCP] - px3[Landmark.WRIST])))
    assert classify_hand(hand, faces=[tiny]).gesture is Gesture.POINTING
