"""Pointing direction on rotated photographs (not rotated landmarks).

Every dev pointing photo points up (N). Each is rotated counter-clockwise by 0, 45, ..., 315
degrees on an expanded canvas and detected again by the real HandLandmarker; a finger that
pointed up now points at 90 + θ degrees, i.e. sector ``Direction.from_angle(90 + θ)``.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
import pytest

from supervisor.gestures.direction import angular_distance_deg
from supervisor.vocabulary import Direction, Gesture

pytestmark = [pytest.mark.models, pytest.mark.data]


@pytest.fixture(scope="module")
def rotation(evaluation: ModuleType, rotated_pointing: Any) -> Any:
    return evaluation.RotationReport(evaluation.classify_detections(rotated_pointing))


def test_right_sector_in_95_percent_of_detected_cases(evaluation: ModuleType, rotation: Any) -> None:
    assert rotation.sector_rate >= 0.95, rotation.as_dict()


def test_every_rotation_is_detected_and_counted(rotation: Any) -> None:
    # The rate above must rest on most of the 49 photos at every angle, not on a few survivors.
    for angle, (images, detected, hits) in rotation.per_rotation().items():
        assert images == 49
        assert detected >= 40, (angle, detected)
        assert hits >= 0.9 * detected, (angle, detected, hits)


def test_rotating_the_photo_ccw_turns_the_angle_ccw(rotation: Any) -> None:
    # Sign check on the continuous angle: the same photo at θ reads about 90° + θ.
    errors = [
        angular_distance_deg(o.result.angle_deg, 90.0 + o.rotation_deg)
        for o in rotation.detected
        if o.result.gesture is Gesture.POINTING
    ]
    assert len(errors) >= 300
    assert float(np.median(errors)) < 12.0
    assert float(np.percentile(errors, 95)) < 22.5


def test_expected_sector_follows_the_documented_sign(evaluation: ModuleType) -> None:
    sample = evaluation.Sample("x.jpg", "pointing", Direction.N)
    outcome = evaluation.Outcome(sample, "pointing", None, 1, rotation_deg=45)
    assert evaluation.RotationReport.expected(outcome) is Direction.NW
    outcome = evaluation.Outcome(sample, "pointing", None, 1, rotation_deg=270)
    assert evaluation.RotationReport.expected(outcome) is Direction.E
