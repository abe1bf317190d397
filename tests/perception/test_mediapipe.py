"""Real MediaPipe on real photographs and videos made from them: landmarkers and the pipeline."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.helpers import first_image, no_hand_image, write_video
from supervisor.config.gestures import GesturesConfig
from supervisor.config.perception import HandsConfig, PerceptionConfig, PoseConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.errors import ModelError, ModelLoadError
from supervisor.gestures.classifier import classify_hand
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.frames import Frame, open_source, read_image
from supervisor.perception.hand_tracks import stop_gestures_of
from supervisor.perception.landmarkers import HandLandmarkerEdge, PoseLandmarkerEdge, RunMode
from supervisor.perception.pipeline import PerceptionPipeline
from supervisor.runtime.camera_source import CameraEvidenceSource
from supervisor.smoothing.landmark_filter import LandmarkSmoother
from supervisor.vocabulary import Fault, Gesture

pytestmark = pytest.mark.models


@pytest.fixture(scope="module")
def still_hands(hand_model_path: Path) -> Iterator[HandLandmarkerEdge]:
    with HandLandmarkerEdge(hand_model_path, HandsConfig(), RunMode.IMAGE) as edge:
        yield edge


def _frame(path: Path) -> Frame:
    return Frame(read_image(path), 0.0, 0)


def test_hand_landmarker_finds_the_hand_in_a_real_photo(
    still_hands: HandLandmarkerEdge, data_dir: Path
) -> None:
    image = first_image(data_dir, "peace")
    hands = still_hands.detect(_frame(image))
    assert len(hands) == 1
    hand = hands[0]
    assert hand.image.shape == (21, 3) and hand.world.shape == (21, 3)
    assert hand.handedness in ("Left", "Right") and hand.handedness_score > 0.5
    x, y, w, h = hand.bbox_px()
    assert x >= 0 and x + w <= hand.image_width and y >= 0 and y + h <= hand.image_height and w * h > 0


def test_no_hand_in_an_empty_scene(still_hands: HandLandmarkerEdge, data_dir: Path) -> None:
    assert still_hands.detect(_frame(no_hand_image(data_dir))) == ()


def test_pose_landmarker_finds_several_people(pose_model_path: Path, data_dir: Path) -> None:
    group = data_dir / "people/openpose__coco__COCO_val2014_000000000241.jpg"  # three people
    with PoseLandmarkerEdge(pose_model_path, PoseConfig(num_poses=4), RunMode.IMAGE) as edge:
        people = edge.detect(_frame(group))
    assert len(people) >= 2
    assert all(p.world is not None and len(p.image) == 33 for p in people)


def test_wrong_model_files_are_refused_with_the_file_named(tmp_path: Path, pose_model_path: Path) -> None:
    garbage = tmp_path / "garbage.task"
    garbage.write_bytes(b"not a model")
    with pytest.raises(ModelLoadError, match=r"garbage\.task: MediaPipe cannot load it"):
        HandLandmarkerEdge(garbage, HandsConfig())
    with pytest.raises(ModelLoadError, match="is it a hand landmarker"):
        HandLandmarkerEdge(pose_model_path, HandsConfig())  # a pose bundle is not a hand bundle


def test_no_mediapipe_noise_or_del_error_at_interpreter_exit(hand_model_path: Path) -> None:
    # Left open on purpose: the exit hook must close it before MediaPipe's executor is gone.
    code = (
        "from pathlib import Path\n"
        "from supervisor.config.perception import HandsConfig\n"
        "from supervisor.perception.landmarkers import HandLandmarkerEdge\n"
        f"edge = HandLandmarkerEdge(Path({str(hand_model_path)!r}), HandsConfig())\n"
        "print('loaded')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "loaded"
    assert "Exception ignored" not in proc.stderr and "TypeError" not in proc.stderr, proc.stderr
    assert "XNNPACK" not in proc.stderr, proc.stderr  # native start-up lines are kept off stderr


def _pipeline(hand: Path, pose: Path | None) -> PerceptionPipeline:
    return PerceptionPipeline(PerceptionConfig(), ProximityConfig(), hand_model=hand, pose_model=pose)


def test_pipeline_turns_a_held_gesture_into_evidence_and_a_lost_hand_into_none(
    hand_model_path: Path, data_dir: Path, make_video: Callable[..., Path]
) -> None:
    palm = first_image(data_dir, "open_palm")
    empty = no_hand_image(data_dir)
    video = make_video([(palm, 10), (empty, 1), (palm, 4), (empty, 12)])  # one missed frame at 10
    with _pipeline(hand_model_path, None) as pipe, open_source(f"video:{video}") as source:
        results = [pipe.process(frame) for frame in source]
    samples = [r.sample for r in results]
    assert all(s is not None and s.evidence_t == r.t_capture for s, r in zip(samples, results, strict=True))
    gestures = [s.hand.gesture if s and s.hand else None for s in samples]
    assert gestures[0] is None  # one frame is never enough
    assert gestures[9] is Gesture.OPEN_PALM
    first = gestures.index(Gesture.OPEN_PALM)
    assert results[first].t_capture - results[0].t_capture <= 0.150
    assert results[10].hands == ()  # MediaPipe saw no hand in frame 10 ...
    assert gestures[10] is Gesture.OPEN_PALM  # ... one missed frame does not drop the evidence
    assert gestures[-1] is None  # the hand left the view
    assert results[5].hands[0].is_operator and results[5].hands[0].track_id is not None
    assert {r.hands[0].track_id for r in results[:10] + results[11:15]} == {results[0].hands[0].track_id}


def test_camera_source_reports_the_video_end_as_camera_stall(
    hand_model_path: Path, pose_model_path: Path, data_dir: Path, make_video: Callable[..., Path]
) -> None:
    # 1.5 s of video, paced in real time: long enough for a loaded machine to process some frames
    # before the end.
    video = make_video([(first_image(data_dir, "fist"), 45)], fps=30.0)
    pipeline = _pipeline(hand_model_path, pose_model_path)
    source = CameraEvidenceSource(open_source(f"video:{video}"), pipeline, camera_timeout_s=0.5).start()
    try:
        seen = []
        for _ in range(500):  # bounded: ~10 s at most
            sample = source.poll(time.monotonic())
            seen.append(sample)
            if sample.finished:
                break
            time.sleep(0.02)
        stats = source.stats()
    finally:
        source.close()
    assert seen[-1].finished and Fault.CAMERA_STALL in seen[-1].faults
    assert any(s.evidence_t is not None and not s.faults for s in seen)
    assert stats.processed >= 1 and stats.frames == 45
    assert stats.processed + stats.dropped <= 45
    # the pose runs on its own thread: a frame has its wait for it, and its time when it was new
    assert {"hand", "pose_wait", "smoothing", "classification"} <= set(stats.last_timings_s)
    assert stats.last_perception_s is not None and stats.last_latency_s is not None
    assert 0 < stats.last_perception_s <= stats.last_latency_s  # part of capture -> published


def test_a_failing_stage_becomes_a_model_error_not_a_crash(
    hand_model_path: Path, data_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Injected fault (the only fake here): a bug in a pure stage after real MediaPipe ran.
    def broken(*_: object, **__: object) -> None:
        raise ValueError("injected classifier bug")

    monkeypatch.setattr("supervisor.perception.hand_tracks.classify_hand", broken)
    frame = _frame(first_image(data_dir, "fist"))
    with _pipeline(hand_model_path, None) as pipe, pytest.raises(ModelError, match="injected classifier bug"):
        pipe.process(frame)


def test_camera_source_turns_a_failing_pipeline_into_perception_error(
    hand_model_path: Path, data_dir: Path, make_video: Callable[..., Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(*_: object, **__: object) -> None:
        raise ValueError("injected classifier bug")

    monkeypatch.setattr("supervisor.perception.hand_tracks.classify_hand", broken)
    video = make_video([(first_image(data_dir, "fist"), 30)], fps=30.0)
    source = CameraEvidenceSource(open_source(f"video:{video}"), _pipeline(hand_model_path, None), 0.5)
    try:  # not started: the first poll starts a file source
        faults: set[Fault] = set()
        for _ in range(300):
            faults |= source.poll(time.monotonic()).faults
            if Fault.PERCEPTION_ERROR in faults:
                break
            time.sleep(0.02)
        assert source.stats().errors >= 1
    finally:
        source.close()
    assert Fault.PERCEPTION_ERROR in faults


def test_observe_puts_the_largest_hand_first(hand_model_path: Path, data_dir: Path) -> None:
    two_hands = data_dir / "people/openpose__coco__COCO_val2014_000000000241.jpg"
    pipe = PerceptionPipeline(
        PerceptionConfig(), ProximityConfig(), hand_model=hand_model_path, pose_model=None, mode=RunMode.IMAGE
    )
    with pipe:
        result = pipe.observe(_frame(two_hands))
    areas = [h.landmarks.area_px() for h in result.hands]
    assert len(areas) == 2 and areas == sorted(areas, reverse=True)
    assert [h.is_operator for h in result.hands] == [True, False]


def test_smoothing_does_not_delay_a_real_fist_to_open_palm_change(
    still_hands: HandLandmarkerEdge, data_dir: Path
) -> None:
    fist = still_hands.detect(_frame(first_image(data_dir, "fist")))[0]
    palm = still_hands.detect(_frame(first_image(data_dir, "open_palm")))[0]
    # Put the palm where the fist was (same wrist), as if the hand opened in place.
    offset = fist.image[0] - palm.image[0]
    opened = HandLandmarks(palm.image + offset, palm.world, palm.handedness, palm.handedness_score,
                           palm.image_width, palm.image_height)
    smoother = LandmarkSmoother(PerceptionConfig().landmark_filter, dropout_s=0.3)
    for k in range(10):
        smoother.update(fist, k / 30)
    first_open = smoother.update(opened, 10 / 30)
    assert classify_hand(first_open).gesture is Gesture.OPEN_PALM


def test_a_bystander_open_palm_stops_although_the_operator_shows_a_fist(
    hand_model_path: Path, data_dir: Path, tmp_path: Path
) -> None:
    fist = read_image(first_image(data_dir, "fist"))  # the operator: the larger hand
    palm = read_image(first_image(data_dir, "open_palm"))
    h, w = fist.shape[:2]
    small = cv2.resize(palm, (w // 2, h // 2))  # a bystander farther away: smaller hand
    side = np.zeros_like(fist)
    side[h // 4 : h // 4 + small.shape[0], : small.shape[1]] = small
    scene = np.hstack([fist, side])
    video = write_video(tmp_path / "two.mp4", [scene] * 8)
    stops = stop_gestures_of(GesturesConfig())
    assert stops == {Gesture.OPEN_PALM}
    pipe = PerceptionPipeline(
        PerceptionConfig(), ProximityConfig(), hand_model=hand_model_path, pose_model=None,
        stop_gestures=stops,
    )
    with pipe, open_source(f"video:{video}") as source:
        results = [pipe.process(frame) for frame in source]
    last = results[-1]
    assert len(last.hands) == 2
    operator = last.operator
    assert operator is not None and operator.filtered is not None
    assert operator.filtered.gesture is Gesture.FIST  # the larger hand stays the operator
    assert last.sample is not None and last.sample.hand is not None
    assert last.sample.hand.gesture is Gesture.OPEN_PALM  # but the bystander's stop is passed on
