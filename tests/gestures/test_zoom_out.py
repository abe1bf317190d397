"""The zoom-out look: the frame padded on every side, looked at again, landmarks mapped back.

Real photos: hands the first look finds must come out of the padded frame where the first look
had them (the mapping), and hands held up close that no earlier look finds must be found, with
the right class (a stop hand that fills the frame, the case a robot must never miss).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from supervisor.config.perception import HandsConfig, PerceptionConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.classifier import classify_hand
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.perception.frames import Frame, read_image
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode
from supervisor.perception.pipeline import PerceptionPipeline
from supervisor.perception.zoom_out import ZoomOut, ZoomOutParams, in_frame, padded, zoom_out_look
from supervisor.vocabulary import Gesture

#: Close-up hands (AryaBhongade, data-extra) in which the whole frame and the second look find
#: no hand; the zoom-out look finds each, and the classifier reads it right.
CLOSE_UPS = {
    "gestures/open_palm/arya__palm__236.jpg": Gesture.OPEN_PALM,
    "gestures/open_palm/arya__palm__281.jpg": Gesture.OPEN_PALM,
    "gestures/thumbs_up/arya__thumbs_up__23.jpg": Gesture.THUMBS_UP,
}


def test_padding_and_the_shift_back_are_inverse() -> None:
    image = np.zeros((100, 200, 3), np.uint8)
    big, pad = padded(image, ZoomOutParams(pad_fraction=0.5))
    assert pad == 100 and big.shape == (300, 400, 3)
    frame_px = np.random.default_rng(1).uniform(0, 100, size=(21, 2))
    found = HandLandmarks(np.hstack([(frame_px + pad) / [400, 300], np.full((21, 1), 0.01)]),
                          np.zeros((21, 3)), "Left", 0.9, 400, 300)
    mapped = in_frame(found, pad, 200, 100)
    assert np.allclose(mapped.image_px, frame_px)
    assert np.allclose(mapped.image[:, 2], 0.01 * 400 / 200)  # z keeps its pixel scale
    assert (mapped.image_width, mapped.image_height) == (200, 100)


@pytest.mark.models
@pytest.mark.data
def test_a_padded_detection_lands_on_the_hand_the_first_look_found(
    sightings: list[Sighting], data_dir: Path, data_extra_dir: Path, hand_model_path: Path
) -> None:
    # Photos of several sources whose hand the first look found: seen again zoomed out, the
    # hand's landmarks must fall back where the first look put them.
    chosen: dict[str, Sighting] = {}
    for s in sightings:
        if s.rotation_deg == 0 and s.looks[:1] == ("first",) and s.sample.label != "negative":
            chosen.setdefault(s.sample.source, s)
    assert len(chosen) >= 8
    edge = HandLandmarkerEdge(hand_model_path, HandsConfig(), RunMode.IMAGE)
    try:
        agreed = 0
        for s in chosen.values():
            root = data_dir if (data_dir / s.sample.file).is_file() else data_extra_dir
            image = read_image(root / s.sample.file)
            found = zoom_out_look(image, lambda big: edge.detect(Frame(big, 0.0, 0)))
            first = s.hands[0]
            palm = float(np.linalg.norm(first.image_px[Landmark.MIDDLE_MCP] - first.image_px[Landmark.WRIST]))
            errors = [float(np.median(np.linalg.norm(h.image_px - first.image_px, axis=1))) for h in found]
            if errors and min(errors) < 0.15 * palm:
                agreed += 1
    finally:
        edge.close()
    assert agreed >= len(chosen) - 2, (agreed, len(chosen))


@pytest.mark.models
@pytest.mark.data
@pytest.mark.parametrize("file", sorted(CLOSE_UPS))
def test_the_zoom_out_look_finds_a_close_up_hand_the_other_looks_miss(
    pipeline: PerceptionPipeline, data_extra_dir: Path, hand_model_path: Path, pose_model_path: Path,
    file: str,
) -> None:
    image = read_image(data_extra_dir / file)
    result = pipeline.observe(Frame(image, 0.0, 0))
    assert [h.look for h in result.hands] == ["zoom_out"], file
    hand = result.hands[0]
    assert hand.result.gesture is CLOSE_UPS[file]
    assert classify_hand(hand.landmarks).gesture is CLOSE_UPS[file]  # classified like any other hand
    x, y, w, h = hand.bbox
    height, width = image.shape[:2]
    assert hand.landmarks.image_width == width and hand.landmarks.image_height == height
    assert -0.1 * width < x and x + w < 1.1 * width and -0.1 * height < y and y + h < 1.1 * height
    # Without the zoom-out look (and the close-up look after it) the photo has no hand: the look is
    # what finds it.
    cfg = PerceptionConfig()
    later_looks_off = {"zoom_out": False, "close_up": False}
    cfg = cfg.model_copy(update={"hands": cfg.hands.model_copy(update=later_looks_off)})
    with PerceptionPipeline(cfg, ProximityConfig(), hand_model=hand_model_path, pose_model=pose_model_path,
                            mode=RunMode.IMAGE) as without:
        assert not without.has_zoom_out
        assert without.observe(Frame(image, 0.0, 0)).hands == ()


@pytest.mark.models
def test_it_runs_only_without_a_hand_and_backs_off_in_a_stream(hand_model_path: Path) -> None:
    look = ZoomOut(hand_model_path, HandsConfig(), backoff_s=0.25)
    blank = Frame(np.zeros((240, 320, 3), np.uint8), 10.0, 0)
    some_hand = HandLandmarks(np.full((21, 3), 0.5), np.zeros((21, 3)), "Left", 0.9, 320, 240)
    try:
        assert not look.due(blank, (some_hand,))  # a hand was found: no zoom-out look
        assert look.due(blank, ())
        assert look.find(blank) == ()
        assert not look.due(Frame(blank.image_bgr, 10.2, 1), ())  # within the back-off
        assert look.due(Frame(blank.image_bgr, 10.3, 2), ())  # after it: looks again
        assert look.looks_run == 1
    finally:
        look.close()


@pytest.mark.models
@pytest.mark.data
def test_the_zoom_out_look_raises_detection_on_both_sets(sightings: list[Sighting]) -> None:
    commands = [s for s in sightings if s.rotation_deg == 0 and s.sample.label != "negative"]
    before = sum(s.found_by(frozenset({"first", "second"})) for s in commands)
    added = [s for s in commands if s.looks[:1] == ("zoom_out",)]
    assert len(commands) == 392
    assert before + len(added) >= 364  # measured 356 -> 366 (the close-up look finds 21 more after it)
    right = [s for s in added if classify_hand(s.hands[0]).gesture.value == s.sample.label]
    assert len(right) >= 0.8 * len(added), [(s.sample.file, len(right)) for s in added]
