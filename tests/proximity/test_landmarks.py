"""PoseLandmarks: the value the perception edge builds from MediaPipe's result."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from supervisor.proximity.landmarks import NUM_POSE_LANDMARKS, PoseLandmark, PoseLandmarks


@dataclass
class _Lm:  # the attributes MediaPipe's NormalizedLandmark / Landmark have
    x: float | None
    y: float | None
    z: float | None
    visibility: float | None = None
    presence: float | None = None


def test_from_task_landmarks_reads_attributes_and_clips_scores() -> None:
    image = [_Lm(i / 40, 0.5, 0.0, 1.2, 0.9) for i in range(33)]
    world = [_Lm(0.01 * i, -0.1, None) for i in range(33)]
    pose = PoseLandmarks.from_task_landmarks(image, world, 640, 480)
    assert pose.visibility[0] == 1.0 and pose.presence[0] == 0.9
    assert pose.world is not None and pose.world[5] == (0.05, -0.1, 0.0)
    assert pose.pixels()[20].tolist() == pytest.approx([320.0, 240.0])
    assert pose.score(PoseLandmark.NOSE) == 0.9


def test_wrong_count_and_bad_values_are_refused() -> None:
    with pytest.raises(ValueError, match="expected 33 landmarks, got 21"):
        PoseLandmarks.from_arrays(np.zeros((21, 3)), np.ones(21), image_width=640, image_height=480)
    bad = np.zeros((NUM_POSE_LANDMARKS, 3))
    bad[3, 1] = math.nan
    with pytest.raises(ValueError, match="finite"):
        PoseLandmarks.from_arrays(bad, np.ones(33), image_width=640, image_height=480)
    with pytest.raises(ValueError, match="image size"):
        PoseLandmarks.from_arrays(np.zeros((33, 3)), np.ones(33), image_width=0, image_height=480)


def test_value_semantics_and_bbox() -> None:
    image = np.zeros((33, 3))
    image[:, 0] = np.linspace(0.25, 0.75, 33)
    image[:, 1] = np.linspace(0.1, 0.9, 33)
    vis = np.ones(33)
    vis[-1] = 0.0  # a landmark that does not count
    a = PoseLandmarks.from_arrays(image, vis, image_width=200, image_height=100)
    b = PoseLandmarks.from_arrays(image, vis, image_width=200, image_height=100)
    assert a == b and hash(a) == hash(b)
    x, y, w, h = a.bbox_px()
    assert (x, y) == pytest.approx((50.0, 10.0))
    assert (w, h) == pytest.approx((200 * 0.5 * 31 / 32, 100 * 0.8 * 31 / 32))
