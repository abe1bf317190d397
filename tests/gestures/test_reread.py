"""The re-read look: a hand read as no gesture takes the gesture only both re-reads agree on.

The combination is pure (``agreed``), checked on results; the look itself runs the real landmark
model on a real photo whose first read is ``unknown`` (an ASL "1" from the sign-language digits
set: the index read bent on the palm detector's crop, straight on the tracking crop and its
mirror), in a still; a stream is not re-read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from supervisor.config.perception import PerceptionConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.evaluation.scoring import Sample
from supervisor.gestures.classifier import GestureResult, classify_hand
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.gestures.reread import REREADS, agreed, classify_with_rereads
from supervisor.perception.frames import Frame, read_image
from supervisor.perception.landmarkers import RunMode
from supervisor.perception.pipeline import WAIT_FOR_OWN_POSE_S, PerceptionPipeline
from supervisor.perception.reread import mirrored
from supervisor.vocabulary import Direction, Gesture

UNKNOWN = GestureResult(Gesture.UNKNOWN, 0.8)
PHOTO = "gestures/pointing/sld__digit1__IMG_4244.jpg"


def _said(gesture: Gesture, confidence: float = 0.9) -> GestureResult:
    return GestureResult(gesture, confidence, 80.0 if gesture is Gesture.POINTING else None,
                         Direction.N if gesture is Gesture.POINTING else None)


def test_only_an_unknown_first_read_is_read_again() -> None:
    first = _said(Gesture.FIST)
    assert agreed(first, [_said(Gesture.PEACE)] * REREADS) is first
    stop = _said(Gesture.OPEN_PALM)
    assert agreed(stop, [_said(Gesture.POINTING)] * REREADS) is stop  # a stop is never re-read away


def test_every_reread_must_agree() -> None:
    both = agreed(UNKNOWN, [_said(Gesture.POINTING, 0.9), _said(Gesture.POINTING, 0.7)])
    assert both.gesture is Gesture.POINTING and both.direction is Direction.N
    assert both.confidence == 0.7  # the less sure of the two
    assert agreed(UNKNOWN, [_said(Gesture.POINTING), _said(Gesture.PEACE)]) is UNKNOWN
    assert agreed(UNKNOWN, [_said(Gesture.POINTING), UNKNOWN]) is UNKNOWN
    assert agreed(UNKNOWN, [UNKNOWN, UNKNOWN]) is UNKNOWN
    assert agreed(UNKNOWN, [_said(Gesture.POINTING)]) is UNKNOWN  # one read left (the other lost its hand)
    assert agreed(UNKNOWN, [_said(Gesture.OPEN_PALM)] * REREADS).gesture is Gesture.OPEN_PALM


def test_mirroring_twice_is_the_hand_and_the_shape_is_unchanged(
    operator_hands: list[tuple[Sample, HandLandmarks]],
) -> None:
    for _, hand in operator_hands[:40]:
        back = mirrored(mirrored(hand))
        assert np.allclose(back.image, hand.image) and np.allclose(back.world, hand.world)
        assert back.handedness == hand.handedness
        assert classify_hand(mirrored(hand)).gesture is classify_hand(hand).gesture


@pytest.mark.models
@pytest.mark.data
def test_a_still_reads_the_hand_again_and_both_rereads_find_the_pointing(
    pipeline: PerceptionPipeline, data_dir: Path,
) -> None:
    result = pipeline.observe(Frame(read_image(data_dir / PHOTO), 0.0, 0))
    operator = result.hands[0]
    assert classify_hand(operator.landmarks, faces=()).gesture is Gesture.UNKNOWN  # the first read
    assert len(operator.rereads) == REREADS
    assert operator.result.gesture is Gesture.POINTING
    assert "reread" in result.timings_s
    # the re-reads are the same hand, back in the frame: wrist and knuckles within half a palm
    # length of the first read's (the fingers are what differs: the index read straight)
    palm_points = [0, 5, 9, 13, 17]
    first_palm = operator.landmarks.image_px[palm_points]
    palm = np.linalg.norm(first_palm[2] - first_palm[0])
    for again in operator.rereads:
        assert np.linalg.norm(again.image_px[palm_points] - first_palm, axis=1).max() < palm / 2
    assert classify_with_rereads(operator.landmarks, ()).gesture is Gesture.UNKNOWN


@pytest.mark.models
@pytest.mark.data
def test_a_stream_is_not_reread(hand_model_path: Path, pose_model_path: Path, data_dir: Path) -> None:
    # Measured (scripts/measure_held_stream.py): re-reading the largest hand of a stream's frame
    # gave no gesture more and 2 false stops more; the next frame reads it on its tracking crop.
    pipe = PerceptionPipeline(PerceptionConfig(), ProximityConfig(), hand_model=hand_model_path,
                              pose_model=pose_model_path, mode=RunMode.VIDEO)
    try:
        first = pipe.process(Frame(read_image(data_dir / PHOTO), 0.0, 0), pose_wait_s=WAIT_FOR_OWN_POSE_S)
    finally:
        pipe.close()
    assert "reread" not in first.timings_s and first.hands[0].rereads == ()
    assert first.hands[0].result.gesture is Gesture.UNKNOWN  # the palm detector's crop, as the still
