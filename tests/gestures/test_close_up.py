"""The close-up look: the hand landmark model on the whole frame, without the palm detector.

Real model, real photos: where MediaPipe's own HandLandmarker finds a hand, this look must put
the same landmarks and the same handedness on it (the model's outputs are read and mapped back
as MediaPipe does); close-up hands that no other look finds must be found and read right; an
empty frame gives nothing.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from supervisor.config.perception import HandsConfig, PerceptionConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.errors import ModelLoadError
from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.perception.close_up import (
    INPUT_PX,
    CloseUp,
    CloseUpParams,
    LandmarkModel,
    close_up_look,
    hand_rect,
    scan_windows,
)
from supervisor.perception.frames import Frame, read_image
from supervisor.perception.landmarkers import RunMode
from supervisor.perception.pipeline import WAIT_FOR_OWN_POSE_S, PerceptionPipeline, PerceptionResult
from supervisor.vocabulary import Gesture

#: Grey 128 px close-ups (itzrahuldas, data-extra) in which neither the whole frame, the second
#: look nor the zoom-out look finds a hand.
CLOSE_UPS = {
    "gestures/open_palm/itzr__palm__100.jpg": Gesture.OPEN_PALM,
    "gestures/open_palm/itzr__palm__41.jpg": Gesture.OPEN_PALM,
    "gestures/fist/itzr__fist__0.jpg": Gesture.FIST,
    "gestures/thumbs_up/itzr__thumbs_up__18.jpg": Gesture.THUMBS_UP,
}


def _upright_hand(width: int = 400, height: int = 300) -> HandLandmarks:
    """A flat hand, fingers up, wrist at (200, 250) px: enough geometry for the crop rule."""
    px = np.zeros((21, 2))
    px[Landmark.WRIST] = (200, 250)
    for finger, x in enumerate((150, 180, 200, 220, 240)):  # thumb .. pinky
        for joint in range(4):
            px[1 + 4 * finger + joint] = (x + (x - 200) * 0.1 * joint, 200 - 25 * joint)
    image = np.hstack([px / [width, height], np.zeros((21, 1))])
    return HandLandmarks(image, np.zeros((21, 3)), "Left", 0.9, width, height)


def _turned(hand: HandLandmarks, degrees: float, about: tuple[float, float]) -> HandLandmarks:
    """``hand`` turned CCW (as seen on screen) by ``degrees`` about ``about``."""
    t = math.radians(degrees)
    # y points down: a CCW turn on screen is (x, y) -> (x cos + y sin, -x sin + y cos)
    turn = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
    px = (hand.image_px - about) @ turn.T + about
    image = np.hstack([px / [hand.image_width, hand.image_height], hand.image[:, 2:]])
    return HandLandmarks(image, hand.world, hand.handedness, hand.handedness_score,
                         hand.image_width, hand.image_height)


def _held_in_front_of_a_stream(
    image: np.ndarray, frames: int, hand_model: Path, pose_model: Path
) -> list[PerceptionResult]:
    """What the stream path (VIDEO mode) sees in ``image`` held still for ``frames`` at 30 fps."""
    with PerceptionPipeline(PerceptionConfig(), ProximityConfig(), hand_model=hand_model,
                            pose_model=pose_model, mode=RunMode.VIDEO) as stream:
        return [stream.process(Frame(image, k / 30, k), pose_wait_s=WAIT_FOR_OWN_POSE_S)
                for k in range(frames)]


def test_the_next_crop_turns_with_the_hand_and_covers_it() -> None:
    upright = _upright_hand()
    centre, side, rotation = hand_rect(upright)
    assert rotation == pytest.approx(0.0, abs=1e-6)
    # MediaPipe's box leaves out the finger tips: x from the thumb IP (140) to the pinky PIP (244),
    # y from the thumb IP (150) to the wrist (250); the crop is twice its longer side, its centre
    # moved up (towards the fingers) by a tenth of its height
    assert side == pytest.approx(2 * (244 - 140))
    assert centre == pytest.approx(np.array([(140 + 244) / 2, (150 + 250) / 2 - 0.1 * (250 - 150)]))
    wrist = np.array([200.0, 250.0])
    for degrees in (45.0, 90.0, -135.0):
        turned = _turned(upright, degrees, (200, 250))
        turned_centre, turned_side, turned_rotation = hand_rect(turned)
        # the crop turns back by what the hand turned, keeps its size, and its centre turns along
        assert math.remainder(turned_rotation + degrees, 360.0) == pytest.approx(0.0, abs=1e-6)
        assert turned_side == pytest.approx(side, rel=1e-6)
        t = math.radians(degrees)
        turn = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
        assert turned_centre == pytest.approx(wrist + turn @ (centre - wrist), abs=1e-6)


@pytest.mark.models
def test_a_bundle_without_the_landmark_model_is_refused_by_name(pose_model_path: Path) -> None:
    with pytest.raises(ModelLoadError, match=r"hand_landmarks_detector\.tflite"):
        LandmarkModel(pose_model_path)


@pytest.mark.models
@pytest.mark.data
def test_it_puts_mediapipes_own_landmarks_and_handedness_on_a_hand_both_find(
    sightings: list[Sighting], data_dir: Path, data_extra_dir: Path, hand_model_path: Path
) -> None:
    # Close-ups the first look found (a hand filling much of the frame, where this look applies):
    # the landmark model run here must agree with MediaPipe's graph running the same model.
    chosen = [s for s in sightings if s.rotation_deg == 0 and s.looks[:1] == ("first",)
              and s.hands[0].area_px() > 0.15 * s.hands[0].image_width * s.hands[0].image_height]
    assert len(chosen) >= 20
    model = LandmarkModel(hand_model_path)
    agreed = same_hand = found = 0
    for s in chosen:
        root = data_dir if (data_dir / s.sample.file).is_file() else data_extra_dir
        hands = close_up_look(read_image(root / s.sample.file), model)
        if not hands:
            continue
        found += 1
        mine, theirs = hands[0], s.hands[0]
        palm = float(np.linalg.norm(theirs.image_px[Landmark.MIDDLE_MCP] - theirs.image_px[Landmark.WRIST]))
        if float(np.median(np.linalg.norm(mine.image_px - theirs.image_px, axis=1))) < 0.15 * palm:
            agreed += 1
            same_hand += mine.handedness == theirs.handedness
    assert found >= 0.7 * len(chosen), (found, len(chosen))
    assert agreed >= 0.9 * found, (agreed, found)
    assert same_hand >= 0.9 * agreed, (same_hand, agreed)


@pytest.mark.models
@pytest.mark.data
@pytest.mark.parametrize("file", sorted(CLOSE_UPS))
def test_the_close_up_look_finds_a_close_up_hand_the_other_looks_miss(
    pipeline: PerceptionPipeline, data_extra_dir: Path, hand_model_path: Path, pose_model_path: Path,
    file: str,
) -> None:
    image = read_image(data_extra_dir / file)
    result = pipeline.observe(Frame(image, 0.0, 0))
    assert [h.look for h in result.hands] == ["close_up"], file
    assert result.hands[0].result.gesture is CLOSE_UPS[file]
    height, width = image.shape[:2]
    assert (result.hands[0].landmarks.image_width, result.hands[0].landmarks.image_height) == (width, height)
    cfg = PerceptionConfig()
    cfg = cfg.model_copy(update={"hands": cfg.hands.model_copy(update={"close_up": False})})
    with PerceptionPipeline(cfg, ProximityConfig(), hand_model=hand_model_path, pose_model=pose_model_path,
                            mode=RunMode.IMAGE) as without:
        assert not without.has_close_up
        assert without.observe(Frame(image, 0.0, 0)).hands == ()  # the look is what finds it


@pytest.mark.models
def test_it_runs_only_without_a_hand_and_backs_off_in_a_stream(hand_model_path: Path) -> None:
    look = CloseUp(hand_model_path, HandsConfig(), backoff_s=0.25)
    blank = Frame(np.full((240, 320, 3), 200, np.uint8), 10.0, 0)
    some_hand = _upright_hand(320, 240)
    assert not look.due(blank, (some_hand,))  # a hand was found: no close-up look
    assert look.due(blank, ())
    assert look.find(blank) == ()  # a bare wall is no hand
    assert not look.due(Frame(blank.image_bgr, 10.2, 1), ())  # within the back-off
    assert look.due(Frame(blank.image_bgr, 10.3, 2), ())  # after it: looks again
    assert look.looks_run == 1


@pytest.mark.models
@pytest.mark.data
def test_the_close_up_look_raises_detection_and_finds_no_hand_in_empty_rooms(
    sightings: list[Sighting],
) -> None:
    commands = [s for s in sightings if s.rotation_deg == 0 and s.sample.label != "negative"]
    added = [s for s in commands if s.looks[:1] == ("close_up",)]  # no earlier look found a hand
    assert len(added) >= 12, len(added)
    empty = [s for s in sightings if s.sample.label == "negative" and "shilan" in s.sample.source]
    assert empty and not any(s.hands for s in empty)


@pytest.mark.models
@pytest.mark.data
def test_in_a_stream_a_stop_held_to_the_lens_becomes_stop_evidence(
    data_extra_dir: Path, hand_model_path: Path, pose_model_path: Path
) -> None:
    # The whole stream path (VIDEO-mode landmarkers, tracking, smoothing): a close-up stop that
    # only this look finds, held for a second at 30 frames/s, is the operator's open palm.
    image = read_image(data_extra_dir / "gestures/open_palm/itzr__palm__100.jpg")
    seen = []
    for result in _held_in_front_of_a_stream(image, 30, hand_model_path, pose_model_path):
        assert result.sample is not None
        hand = result.sample.hand
        seen.append(None if hand is None else hand.gesture)
        if result.operator is not None:
            assert result.operator.look == "close_up"
    first = seen.index(Gesture.OPEN_PALM)
    assert first <= 5, seen
    assert all(g is Gesture.OPEN_PALM for g in seen[first:]), seen  # no back-off while it finds it


def test_the_scan_windows_cover_the_frame_and_overlap() -> None:
    params = CloseUpParams(scan_sides=(0.5,))
    windows = scan_windows(640, 480, params)
    assert len(windows) == 4 * 3  # side 240 px, a step of 160 px: 4 across, 3 down
    # each window's top-left and bottom-right corner in the frame: (x0, x1), (y0, y1)
    corners = [w @ np.array([[0, 0, 1], [INPUT_PX, INPUT_PX, 1]]).T for w in windows]
    assert min(c[0, 0] for c in corners) == pytest.approx(0)
    assert max(c[0, 1] for c in corners) == pytest.approx(640)
    assert min(c[1, 0] for c in corners) == pytest.approx(0)
    assert max(c[1, 1] for c in corners) == pytest.approx(480)
    assert all(c[0, 1] - c[0, 0] == pytest.approx(240) for c in corners)
    assert scan_windows(640, 480, CloseUpParams(scan_sides=())) == []


@pytest.mark.models
@pytest.mark.data
def test_in_a_stream_the_scan_finds_a_washed_out_hand_and_then_tracks_it(
    data_dir: Path, hand_model_path: Path, pose_model_path: Path
) -> None:
    # A pointing hand against a bright window that the palm detector misses in every look and
    # that does not fill the frame: a stream's looks scan two windows each, 0.25 s apart, so
    # the scan reaches it within a few looks; from then on each frame looks where it was.
    image = read_image(data_dir / "gestures/pointing/subhih__1-hand__3_pic00053.jpg")
    windows = len(scan_windows(image.shape[1], image.shape[0], CloseUpParams()))
    one_pass = round(30 * 0.25 * (windows / 2 + 1))  # frames until a stream has tried every window
    results = _held_in_front_of_a_stream(image, one_pass + 30, hand_model_path, pose_model_path)
    looks = [tuple(h.look for h in result.hands) for result in results]
    first = next(k for k, found in enumerate(looks) if found)
    assert first <= one_pass, looks
    assert looks[first] == ("close_up",)
    assert all(found == ("close_up",) for found in looks[first:]), looks  # tracked every frame
