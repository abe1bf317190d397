"""Property tests on real landmark sets: rotating, scaling or mirroring a hand keeps its class.

The landmark sets are real MediaPipe detections of the dev photos; hypothesis picks one and
transforms its 3D landmarks (the pixel-scaled image landmarks, and the world landmarks alike):

- any 3D rotation, uniform scale and mirror leaves every finger's extended/folded membership
  unchanged, hence the class of shapes that do not depend on image direction (open palm, fist,
  peace);
- a rotation in the image plane, scale and mirror keep every class, pointing included, and turn
  the pointing angle by exactly the rotation (a mirror reflects it); thumbs up keeps its class as
  long as the thumb stays within the "up" tolerance (turned further it is legitimately not a
  thumbs-up, see ``test_unknown_shapes.py``).

The size gate (``min_palm_px``) is a deliberate non-invariance: hands are scaled only where their
palm stays well above it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from supervisor.gestures.classifier import GestureResult, classify_features, classify_hand
from supervisor.gestures.direction import angular_distance_deg
from supervisor.gestures.features import compute_features
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.vocabulary import Gesture

pytestmark = [pytest.mark.models, pytest.mark.data]

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SHAPE_ONLY = {Gesture.OPEN_PALM, Gesture.FIST, Gesture.PEACE}
MIN_PALM_FOR_SCALING_PX = 40.0


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cz, sz = math.cos(yaw), math.sin(yaw)
    cy, sy = math.cos(pitch), math.sin(pitch)
    cx, sx = math.cos(roll), math.sin(roll)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    result: np.ndarray = rz @ ry @ rx
    return result


def _in_plane(theta_deg: float) -> np.ndarray:
    """Counter-clockwise *as seen in the image* (y points down): up (0, -1) turns to 90° + θ."""
    t = math.radians(theta_deg)
    return np.array([[math.cos(t), math.sin(t), 0.0], [-math.sin(t), math.cos(t), 0.0], [0, 0, 1.0]])


def _transform(hand: HandLandmarks, matrix: np.ndarray, scale: float, mirror: bool) -> HandLandmarks:
    """Apply ``scale * matrix`` (after an optional left-right mirror) to both 3D landmark sets."""
    flip = np.diag([-1.0, 1.0, 1.0]) if mirror else np.eye(3)
    m = scale * matrix @ flip
    px3 = hand.image_px3
    centre = px3.mean(axis=0)
    moved = (px3 - centre) @ m.T + centre
    size = np.array([hand.image_width, hand.image_height, hand.image_width], dtype=np.float64)
    world = (hand.world - hand.world.mean(axis=0)) @ (matrix @ flip).T
    other = {"Left": "Right", "Right": "Left"}[hand.handedness]
    return HandLandmarks(
        image=moved / size,
        world=world,
        handedness=other if mirror else hand.handedness,
        handedness_score=hand.handedness_score,
        image_width=hand.image_width,
        image_height=hand.image_height,
    )


def _palm_px(hand: HandLandmarks) -> float:
    px = hand.image_px
    return float(np.linalg.norm(px[Landmark.MIDDLE_MCP] - px[Landmark.WRIST]))


class _Pool(list[tuple[HandLandmarks, GestureResult]]):
    """The real hands; a short repr keeps hypothesis' failure reports readable."""

    def __repr__(self) -> str:
        return f"<{len(self)} real hands>"


@pytest.fixture(scope="module")
def classified(operator_hands: Any) -> _Pool:
    return _Pool((hand, classify_hand(hand)) for _, hand in operator_hands if _palm_px(hand) >= 20.0)


def _thumbs_up_shape_score(result: GestureResult) -> float:
    """The thumbs-up template's score without its image-direction term."""
    assert result.memberships is not None
    m = result.memberships
    score = m.extended[4]
    for folded in m.folded[:4]:
        score *= folded
    return score


def _turned(hand: HandLandmarks, theta: float, scale: float, mirror: bool) -> GestureResult:
    """Classify ``hand`` turned in the image plane, scaled (unless that makes it too small to
    judge) and optionally mirrored."""
    if _palm_px(hand) * scale < MIN_PALM_FOR_SCALING_PX / 2:
        scale = 1.0
    return classify_hand(_transform(hand, _in_plane(theta), scale, mirror))


def _pick(pool: list[Any], index: int) -> Any:
    assert pool
    return pool[index % len(pool)]


angles = st.floats(-math.pi, math.pi, allow_nan=False)
scales = st.floats(0.6, 4.0, allow_nan=False)


@SETTINGS
@given(index=st.integers(0, 10_000), euler=st.tuples(angles, angles, angles), scale=scales,
       mirror=st.booleans())
def test_finger_states_unchanged_by_any_3d_rotation_scale_mirror(
    classified: Any, index: int, euler: tuple[float, float, float], scale: float, mirror: bool
) -> None:
    hand, before = _pick(classified, index)
    moved = _transform(hand, _rotation(*euler), scale, mirror)
    after = classify_features(compute_features(moved))  # size gate not applied: projection changes
    assert before.memberships is not None and after.memberships is not None
    np.testing.assert_allclose(after.memberships.extended, before.memberships.extended, atol=1e-6)
    np.testing.assert_allclose(after.memberships.folded, before.memberships.folded, atol=1e-6)
    assert before.features is not None and after.features is not None  # the shape checks' numbers
    np.testing.assert_allclose(after.features.numbers, before.features.numbers, atol=1e-6)
    if before.gesture in SHAPE_ONLY:
        assert after.gesture is before.gesture
        assert after.confidence == pytest.approx(before.confidence, abs=1e-6)


@SETTINGS
@given(index=st.integers(0, 10_000), theta=st.floats(-180.0, 180.0, allow_nan=False),
       scale=scales, mirror=st.booleans())
def test_class_unchanged_by_in_plane_rotation_scale_mirror(
    classified: Any, index: int, theta: float, scale: float, mirror: bool
) -> None:
    pool = [(h, r) for h, r in classified if r.gesture not in (Gesture.THUMBS_UP, Gesture.UNKNOWN)]
    hand, before = _pick(pool, index)
    after = _turned(hand, theta, scale, mirror)
    assert after.gesture is before.gesture
    assert after.confidence == pytest.approx(before.confidence, abs=1e-6)
    if before.gesture is Gesture.POINTING:
        assert before.angle_deg is not None and after.angle_deg is not None
        base = 180.0 - before.angle_deg if mirror else before.angle_deg
        assert angular_distance_deg(after.angle_deg, base + theta) < 1e-6


@SETTINGS
@given(index=st.integers(0, 10_000), theta=st.floats(-180.0, 180.0, allow_nan=False),
       scale=scales, mirror=st.booleans())
def test_unknown_shapes_stay_unknown_in_any_image_orientation(
    classified: Any, index: int, theta: float, scale: float, mirror: bool
) -> None:
    # Only a thumbs-down (a thumbs-up shape with the thumb pointing elsewhere) may become a
    # thumbs-up when the image turns; every other unknown shape stays unknown.
    pool = [
        (h, r)
        for h, r in classified
        if r.gesture is Gesture.UNKNOWN and r.features is not None and _thumbs_up_shape_score(r) < 0.5
    ]
    assert len(pool) >= 20
    hand, _ = _pick(pool, index)
    assert _turned(hand, theta, scale, mirror).gesture is Gesture.UNKNOWN


@SETTINGS
@given(index=st.integers(0, 10_000), theta=st.floats(-15.0, 15.0, allow_nan=False),
       scale=scales, mirror=st.booleans())
def test_thumbs_up_survives_small_tilts_scale_and_mirror(
    classified: Any, index: int, theta: float, scale: float, mirror: bool
) -> None:
    pool = [
        (h, r)
        for h, r in classified
        if r.gesture is Gesture.THUMBS_UP
        and r.confidence >= 0.8
        and r.features is not None
        and angular_distance_deg(r.features.thumb_angle_deg, 90.0) <= 20.0
        # the knuckle line too: one 25-40° from upright may leave the 40° tolerance when tilted 15°
        and angular_distance_deg(r.features.knuckle_angle_deg, 90.0) <= 20.0
    ]
    assert len(pool) >= 10
    hand, _ = _pick(pool, index)
    assert _turned(hand, theta, scale, mirror).gesture is Gesture.THUMBS_UP


def test_property_pool_covers_every_gesture(classified: Any) -> None:
    seen = {r.gesture for _, r in classified}
    assert {g for g in Gesture if g is not Gesture.UNKNOWN} <= seen


@SETTINGS
@given(index=st.integers(0, 10_000), pad_x=st.integers(0, 2000), pad_y=st.integers(0, 2000))
def test_same_pixels_on_a_canvas_of_another_aspect_ratio_change_nothing(
    classified: Any, index: int, pad_x: int, pad_y: int
) -> None:
    # Normalised coordinates depend on the image size; the classifier must work in pixels, so
    # the same hand on a wider or taller canvas (padding on the left and top) reads the same.
    hand, before = _pick(classified, index)
    width, height = hand.image_width + 2 * pad_x, hand.image_height + 2 * pad_y
    px3 = hand.image_px3 + np.array([pad_x, pad_y, 0.0])
    padded = HandLandmarks(px3 / np.array([width, height, width], dtype=np.float64), hand.world,
                           hand.handedness, hand.handedness_score, width, height)
    after = classify_hand(padded)
    assert after.gesture is before.gesture
    assert after.confidence == pytest.approx(before.confidence, abs=1e-6)
    if before.angle_deg is not None:
        assert after.angle_deg is not None
        assert angular_distance_deg(after.angle_deg, before.angle_deg) < 1e-6
