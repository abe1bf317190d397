"""``evaluate --distance``: the frames are built at the scale and place the camera model gives."""

from __future__ import annotations

import numpy as np
import pytest

from supervisor.config.proximity import CameraConfig
from supervisor.evaluation import distance
from supervisor.evaluation.scoring import Sample
from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.proximity.camera import CameraGeometry

CAMERA = CameraGeometry.from_config(CameraConfig())  # 1280x720, 60° horizontal


def test_the_palm_at_3_m_is_about_35_px_in_the_default_camera() -> None:
    assert CAMERA.width_px == 1280 and CAMERA.height_px == 720
    assert distance.palm_px_at(CAMERA, 3.0) == pytest.approx(35.1, abs=0.1)
    # the pinhole: twice as far, half as large
    assert distance.palm_px_at(CAMERA, 4.0) == pytest.approx(distance.palm_px_at(CAMERA, 2.0) / 2)


def _photo_with_square(width: int, height: int, centre: tuple[int, int], side: int) -> np.ndarray:
    photo = np.zeros((height, width, 3), dtype=np.uint8)
    x, y = centre
    photo[y - side // 2 : y + side // 2, x - side // 2 : x + side // 2] = 255
    return photo


def _white_box(frame: np.ndarray) -> tuple[float, float, float]:
    ys, xs = np.nonzero(frame[:, :, 0] > 200)
    return float(xs.mean()), float(ys.mean()), float(xs.max() - xs.min() + 1)


@pytest.mark.parametrize("scale", [0.25, 0.5, 1.6])
def test_the_photo_is_scaled_and_its_hand_lands_where_the_operator_holds_it(scale: float) -> None:
    photo = _photo_with_square(640, 480, (400, 200), 80)
    frame = distance.operator_frame(photo, scale, (400.0, 200.0), CAMERA, 3.0)
    assert frame.shape == (720, 1280, 3)
    x, y, side = _white_box(frame)
    want_x, want_y = distance.hand_centre_at(CAMERA, 3.0)
    assert (x, y) == (pytest.approx(want_x, abs=1.5), pytest.approx(want_y, abs=1.5))
    assert side == pytest.approx(80 * scale, abs=1.5)
    # outside the photo: the flat grey background
    assert frame[0, 0].tolist() == [distance.BACKGROUND] * 3


def test_a_photo_larger_than_the_frame_is_cut_not_refused() -> None:
    photo = _photo_with_square(640, 480, (10, 10), 20)
    frame = distance.operator_frame(photo, 8.0, (10.0, 10.0), CAMERA, 1.5)
    assert frame.shape == (720, 1280, 3)
    assert (frame[:, :, 0] > 200).any()


def _hand(palm_px: float, width: int = 640, height: int = 480) -> HandLandmarks:
    image = np.full((21, 3), 0.5)
    image[:, 0] = np.linspace(0.4, 0.6, 21)
    image[Landmark.WRIST] = (0.5, 0.5, 0.0)
    image[Landmark.MIDDLE_MCP] = (0.5, 0.5 - palm_px / height, 0.0)
    return HandLandmarks(image, np.zeros((21, 3)), "Right", 0.9, width, height)


def _sighting(hands: tuple[HandLandmarks, ...]) -> Sighting:
    return Sighting(Sample("a.jpg", "open_palm", "s"), 0, hands, ("first",) * len(hands), (), len(hands),
                    second_look_ran=False, second_look_s=0.0)


def test_the_scale_makes_the_measured_palm_the_camera_models_palm() -> None:
    place = distance.placement(_sighting((_hand(120.0),)), 640, 480)
    assert place.measured and place.palm_px == pytest.approx(120.0)
    target = distance.palm_px_at(CAMERA, 3.0)
    assert place.scale_for(target) * 120.0 == pytest.approx(target)


def test_a_photo_without_a_hand_gets_a_palm_from_its_own_size_only() -> None:
    place = distance.placement(_sighting(()), 300, 200)
    assert not place.measured
    assert place.palm_px == pytest.approx(distance.FALLBACK_PALM_OF_SHORTER_SIDE * 200)
    assert place.hand_centre_px == (150.0, 100.0)


def test_the_cache_key_names_every_choice_the_frame_depends_on() -> None:
    key = distance.frame_key(CAMERA, 3.0)
    for part in ("distance=3m", f"palm={distance.PALM_LENGTH_M}", "1280x720", "fallback=", "beside="):
        assert part in key
    assert distance.frame_key(CAMERA, 3.0) != distance.frame_key(CAMERA, 4.0)
