"""The second look: crops around pose wrists, rotated forearm-up, landmarks mapped back.

Real photos of people with a hand raised (linto-ai: one man at a webcam): the first look's own
hand is hidden from the second look, which must find it again around the pose's wrist and put
its landmarks back where the first look had them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.classifier import classify_hand
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.perception.frames import read_image
from supervisor.perception.pipeline import PerceptionPipeline
from supervisor.perception.second_look import SecondLookParams, crops_needed, cut, second_look, wrist_crop
from supervisor.proximity.landmarks import PoseLandmarks

pytestmark = [pytest.mark.models, pytest.mark.data]


def _with_a_person(sightings: list[Sighting]) -> list[Sighting]:
    return [s for s in sightings if s.rotation_deg == 0 and s.sample.source.startswith("linto")
            and s.hands and s.sample.label != "negative"]


def _poses(pipeline: PerceptionPipeline, path: Path) -> tuple[np.ndarray, list[PoseLandmarks]]:
    from supervisor.perception.frames import Frame

    image = read_image(path)
    result = pipeline.observe(Frame(image, 0.0, 0))
    return image, [p.pose for p in result.persons]


def test_second_look_finds_the_hand_the_first_look_found(
    pipeline: PerceptionPipeline, sightings: list[Sighting], data_dir: Path, hand_model_path: Path
) -> None:
    from supervisor.config.perception import HandsConfig
    from supervisor.perception.frames import Frame
    from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode

    chosen = _with_a_person(sightings)[::6][:8]
    assert len(chosen) == 8
    crop_edge = HandLandmarkerEdge(hand_model_path, HandsConfig(num_hands=1), RunMode.IMAGE)
    try:
        agreed = 0
        for s in chosen:
            image, poses = _poses(pipeline, data_dir / s.sample.file)
            first = s.hands[0]
            found = second_look(image, (), poses, lambda c: crop_edge.detect(Frame(c, 0.0, 0)))
            if not found:
                continue
            again = found[0]
            palm = float(np.linalg.norm(first.image_px[Landmark.MIDDLE_MCP] - first.image_px[Landmark.WRIST]))
            error = float(np.median(np.linalg.norm(again.image_px - first.image_px, axis=1)))
            assert error < 0.15 * palm, (s.sample.file, error, palm)
            assert classify_hand(again).gesture is classify_hand(first).gesture, s.sample.file
            agreed += 1
    finally:
        crop_edge.close()
    assert agreed >= 6


def test_nothing_runs_when_every_wrist_has_its_hand(pipeline: PerceptionPipeline, sightings: list[Sighting],
                                                    data_dir: Path) -> None:
    s = _with_a_person(sightings)[0]
    _, poses = _poses(pipeline, data_dir / s.sample.file)
    assert poses
    hands = s.hands * 2 * len(poses)  # as many hands as wrists
    assert crops_needed(hands, poses, SecondLookParams()) == []
    calls: list[int] = []
    second_look(np.zeros((480, 640, 3), np.uint8), hands, poses, lambda c: calls.append(1) or ())
    assert calls == []


def test_crop_puts_the_forearm_upright() -> None:
    # An arm pointing right in the image (elbow left of the wrist): the crop turns it up, so the
    # pixel just beyond the wrist along the forearm lands straight above the crop's centre.
    params = SecondLookParams(crop_size_px=100)
    wrist, elbow = np.array([300.0, 200.0]), np.array([200.0, 200.0])
    crop = wrist_crop(wrist, elbow, params)
    image = np.zeros((400, 600, 3), np.uint8)
    image[195:205, 330:340] = 255  # a patch 0.35 forearms beyond the wrist: the crop centre
    image[195:205, 370:380] = 128  # further along the forearm: above the centre in the crop
    patch = cut(image, crop, params)
    ys, xs = np.nonzero(patch[:, :, 0] == 128)
    assert abs(xs.mean() - 50) < 3 and ys.mean() < 40
    ys, xs = np.nonzero(patch[:, :, 0] == 255)
    assert abs(xs.mean() - 50) < 3 and abs(ys.mean() - 50) < 3


def test_landmarks_map_back_through_the_crop() -> None:
    from supervisor.perception.second_look import to_frame

    params = SecondLookParams(crop_size_px=200)
    crop = wrist_crop(np.array([320.0, 240.0]), np.array([420.0, 340.0]), params)
    crop_px = np.random.default_rng(0).uniform(0, 200, size=(21, 2))
    image = np.hstack([crop_px / 200.0, np.zeros((21, 1))])
    hand = HandLandmarks(image, np.zeros((21, 3)), "Left", 0.9, 200, 200)
    mapped = to_frame(hand, crop, 640, 480)
    expected = crop_px @ crop.to_frame[:, :2].T + crop.to_frame[:, 2]
    assert np.allclose(mapped.image_px, expected)
    assert mapped.image_width == 640 and mapped.image_height == 480


def test_in_a_stream_a_fruitless_look_waits_before_the_next(
    pipeline: PerceptionPipeline, sightings: list[Sighting], data_dir: Path, hand_model_path: Path
) -> None:
    from supervisor.config.perception import HandsConfig
    from supervisor.perception.frames import Frame
    from supervisor.perception.second_look import SecondLook

    s = _with_a_person(sightings)[0]
    image, poses = _poses(pipeline, data_dir / s.sample.file)
    blank = np.zeros_like(image)  # the pose's wrists, but no hand anywhere: every look fails
    look = SecondLook(hand_model_path, HandsConfig(), backoff_s=0.5)
    try:
        assert look.find(Frame(blank, 10.0, 0), (), poses) == ()
        ran = look.crops_run
        assert ran >= 1
        assert look.find(Frame(blank, 10.3, 1), (), poses) == ()  # within the back-off
        assert look.crops_run == ran
        look.find(Frame(blank, 10.6, 2), (), poses)  # after it: looks again
        assert look.crops_run > ran
        found = look.find(Frame(image, 11.2, 3), (), poses)  # the real photo: the hand is found
        assert found
    finally:
        look.close()


def test_in_a_stream_the_crops_are_tracked_and_find_what_a_still_look_finds(
    pipeline: PerceptionPipeline, sightings: list[Sighting], data_dir: Path, hand_model_path: Path
) -> None:
    from supervisor.config.perception import HandsConfig
    from supervisor.gestures.landmarks import Landmark
    from supervisor.perception.frames import Frame
    from supervisor.perception.landmarkers import RunMode
    from supervisor.perception.second_look import SecondLook

    s = _with_a_person(sightings)[0]
    image, poses = _poses(pipeline, data_dir / s.sample.file)
    still = SecondLook(hand_model_path, HandsConfig())
    stream = SecondLook(hand_model_path, HandsConfig(), mode=RunMode.VIDEO)
    try:
        expected = still.find(Frame(image, 0.0, 0), (), poses)
        assert expected
        for k in range(4):  # the same view frame after frame: tracked from the second frame on
            found = stream.find(Frame(image, k / 30, k), (), poses)
            assert len(found) == len(expected)
            for a, b in zip(found, expected, strict=True):
                offset = np.linalg.norm(a.image_px[Landmark.WRIST] - b.image_px[Landmark.WRIST])
                assert offset < 0.25 * np.sqrt(b.area_px())  # the same hand, within a quarter of its size
    finally:
        still.close()
        stream.close()
