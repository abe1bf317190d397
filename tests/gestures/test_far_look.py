"""The far look: a far operator's hand, too small for the palm detector in the whole frame.

Real models on a real photograph: a man holding up a stop hand at his webcam (linto-ai, about
0.7 m away), rebuilt as the 1280x720 frame of the same man 3 m away (``evaluate --distance``'s
construction: his palm 35 px long). No other look finds the hand there; the far look does, and
it reads stop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from supervisor.config.perception import HandsConfig, PerceptionConfig
from supervisor.config.proximity import CameraConfig, ProximityConfig
from supervisor.evaluation import distance
from supervisor.gestures.classifier import classify_hand
from supervisor.perception.far_look import FarLook
from supervisor.perception.frames import Frame, read_image
from supervisor.perception.landmarkers import RunMode
from supervisor.perception.pipeline import PerceptionPipeline
from supervisor.proximity.camera import CameraGeometry
from supervisor.vocabulary import Gesture

STOP_AT_3_M = "gestures/open_palm/linto__hello__hello.5ec5643e-a8e4-11eb-b8fc-84ef18797359.jpg"
CAMERA = CameraGeometry.from_config(CameraConfig())

pytestmark = pytest.mark.models


def _at_3_m(pipeline: PerceptionPipeline, data_dir: Path) -> np.ndarray:
    image = read_image(data_dir / STOP_AT_3_M)
    near = pipeline.observe(Frame(image, 0.0, 0))
    assert [h.look for h in near.hands] == ["first"]
    palm = distance.palm_px(near.hands[0].landmarks)
    centre = near.hands[0].landmarks.image_px.mean(axis=0)
    return distance.operator_frame(image, distance.palm_px_at(CAMERA, 3.0) / palm,
                                   (float(centre[0]), float(centre[1])), CAMERA, 3.0)


@pytest.mark.data
def test_the_far_look_finds_a_stop_hand_at_3_m_that_the_other_looks_miss(
    pipeline: PerceptionPipeline, data_dir: Path, hand_model_path: Path, pose_model_path: Path
) -> None:
    frame = _at_3_m(pipeline, data_dir)
    target = distance.palm_px_at(CAMERA, 3.0)
    far = pipeline.observe(Frame(frame, 0.0, 1))
    assert [h.look for h in far.hands] == ["far"]
    hand = far.hands[0]
    assert hand.result.gesture is Gesture.OPEN_PALM
    assert classify_hand(hand.landmarks).gesture is Gesture.OPEN_PALM
    assert (hand.landmarks.image_width, hand.landmarks.image_height) == (1280, 720)
    assert distance.palm_px(hand.landmarks) == pytest.approx(target, rel=0.3)

    cfg = PerceptionConfig()
    cfg = cfg.model_copy(update={"hands": cfg.hands.model_copy(update={"far": False})})
    with PerceptionPipeline(cfg, ProximityConfig(), hand_model=hand_model_path, pose_model=pose_model_path,
                            mode=RunMode.IMAGE) as without:
        assert without.observe(Frame(frame, 0.0, 1)).hands == ()  # the far look is what finds it


def test_it_runs_only_without_a_hand_on_large_frames_and_backs_off_in_a_stream(hand_model_path: Path) -> None:
    look = FarLook(hand_model_path, HandsConfig(), backoff_s=0.25, scan_per_look=3)
    try:
        blank = Frame(np.full((720, 1280, 3), 128, np.uint8), 10.0, 0)
        assert not look.due(Frame(np.zeros((240, 320, 3), np.uint8), 10.0, 0), ())  # too small for tiles
        assert look.due(blank, ())
        assert look.find(blank) == ()  # a grey frame holds no hand
        assert look.tiles_run == 3  # a stream's look tries a few tiles, not all 15
        assert not look.due(Frame(blank.image_bgr, 10.2, 1), ())  # within the back-off
        assert look.due(Frame(blank.image_bgr, 10.3, 2), ())  # after it: looks again
        look.find(Frame(blank.image_bgr, 10.3, 2))
        assert look.tiles_run == 6
    finally:
        look.close()


@pytest.mark.data
def test_in_a_stream_the_scan_reaches_a_far_hand_and_then_looks_only_at_its_tile(
    pipeline: PerceptionPipeline, data_dir: Path, hand_model_path: Path
) -> None:
    frame = _at_3_m(pipeline, data_dir)
    look = FarLook(hand_model_path, HandsConfig(), backoff_s=0.25, scan_per_look=3)
    try:
        found_at = None
        for k in range(60):  # 2 s at 30 frames/s: 15 tiles, 3 a look, 0.25 s apart
            now = Frame(frame, k / 30.0, k)
            if look.due(now, ()) and look.find(now):
                found_at = k
                break
        assert found_at is not None
        for k in range(found_at + 1, found_at + 6):  # held still: one tile per frame, found each time
            before = look.tiles_run
            hands = look.find(Frame(frame, k / 30.0, k))
            assert len(hands) == 1 and classify_hand(hands[0]).gesture is Gesture.OPEN_PALM
            assert look.tiles_run == before + 1
    finally:
        look.close()
