"""Interpretable, orientation-free geometry of one hand.

The *shape* numbers (finger curls, thumb position) are joint angles and ratios of distances
inside the hand, so they do not change when the hand is rotated in any direction, scaled or
mirrored (a left hand is a mirrored right hand). They are measured in 3D, in MediaPipe's image
landmarks scaled to pixels (x by the width, y by the height, z by the width, as MediaPipe scales
z like x; this also corrects the image aspect ratio). The same measurement in the world
landmarks (metres) is kept for diagnostics only: on the development photographs the world
landmarks often bend an extended finger (an up-pointing index read as curled in most rotated
copies of some photos); deciding on world-landmark curls gave 92.7 % accuracy and 90.8 % right
pointing sectors under rotation, against 95.0 % and 96.9 % with image-landmark curls at the same
thresholds (see ``scripts/evaluate_gestures.py``).

The two *image angles* (thumb and index direction) are measured in pixels and are the only place
where image orientation enters, on purpose: "thumbs up" and "pointing north" are defined in
image terms.

Palm frame: ``along`` points from the wrist to the middle-finger MCP, ``across`` from the pinky
MCP to the index MCP, made orthogonal to ``along`` (towards the thumb side). Lengths are in
*palm lengths* (wrist to middle MCP), so they do not depend on the size of the hand or its
distance from the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from supervisor.gestures.landmarks import FloatArray, HandLandmarks, Landmark
from supervisor.gestures.shape_check import shape_numbers

#: (MCP, PIP, DIP, TIP) of the four fingers, in the order index, middle, ring, pinky.
FINGER_JOINTS: tuple[tuple[Landmark, Landmark, Landmark, Landmark], ...] = (
    (Landmark.INDEX_MCP, Landmark.INDEX_PIP, Landmark.INDEX_DIP, Landmark.INDEX_TIP),
    (Landmark.MIDDLE_MCP, Landmark.MIDDLE_PIP, Landmark.MIDDLE_DIP, Landmark.MIDDLE_TIP),
    (Landmark.RING_MCP, Landmark.RING_PIP, Landmark.RING_DIP, Landmark.RING_TIP),
    (Landmark.PINKY_MCP, Landmark.PINKY_PIP, Landmark.PINKY_DIP, Landmark.PINKY_TIP),
)

# Every finger joint but the index MCP (which sits next to the thumb's base): a folded thumb's
# tip rests on or near one of them, an extended one is away from all.
_THUMB_REST_POINTS = tuple(
    joint for joints in FINGER_JOINTS for joint in joints if joint is not Landmark.INDEX_MCP
)

_MIN_LENGTH = 1e-9


@dataclass(frozen=True, slots=True)
class ShapeGeometry:
    """The orientation-free shape numbers of one 3D landmark set.

    Attributes:
        curl_deg: per finger (index, middle, ring, pinky) the sum of the flexion angles at MCP,
            PIP and DIP in degrees: about 20-80 for a straight finger, 150-250 for a curled one.
        thumb_out: how far the thumb tip sticks out beyond the index MCP across the palm, in palm
            lengths (positive: on the thumb side, away from the palm; a folded thumb is negative).
        thumb_gap: distance from the thumb tip to the nearest finger joint (all but the index
            MCP), in palm lengths: small when the thumb lies on the fingers or the palm.
    """

    curl_deg: tuple[float, float, float, float]
    thumb_out: float
    thumb_gap: float

    @property
    def thumb_reach(self) -> float:
        """``thumb_out + thumb_gap``: large only when the thumb is both out and free."""
        return self.thumb_out + self.thumb_gap


@dataclass(frozen=True, slots=True)
class HandFeatures:
    """The few numbers the classifier decides on.

    Attributes:
        shape: the shape numbers the classifier uses (measured in the pixel-scaled image
            landmarks).
        world: the same numbers measured in the world landmarks (diagnostics only).
        thumb_angle_deg: direction of the whole thumb (CMC to tip) in the image,
            counter-clockwise from image right, in pixels (aspect-ratio correct); 90 = thumb up.
            Measured over its three segments rather than the last two (MCP to tip): a tip or MCP
            placed a little off on a thumbs up (a thumb against a busy background, a blurred
            thumb) tilts the short baseline far more than the long one.
        index_angle_deg: direction of the index finger (MCP to tip) in the image, same convention.
        index_length_ratio: projected length of the index finger (MCP to tip) in the image
            divided by the projected palm length; small when the finger points at the camera.
        knuckle_angle_deg: direction of the knuckle line (pinky MCP to index MCP) in the image,
            same convention: 90 when the folded fingers are stacked upright under the thumb, as
            in a thumbs up; a thumb held sideways turns it sideways too.
        numbers: the whole shape, for the learned checks
            (:func:`supervisor.gestures.shape_check.shape_numbers`).
    """

    shape: ShapeGeometry
    world: ShapeGeometry
    thumb_angle_deg: float
    index_angle_deg: float
    index_length_ratio: float
    knuckle_angle_deg: float
    numbers: tuple[float, ...]


def _angle_between(a: FloatArray, b: FloatArray) -> float:
    """Angle in degrees between two vectors (0 when either is degenerate)."""
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na < _MIN_LENGTH or nb < _MIN_LENGTH:
        return 0.0
    cosine = float(np.dot(a, b)) / (na * nb)
    return math.degrees(math.acos(max(-1.0, min(1.0, cosine))))


def image_angle_deg(vector_px: FloatArray) -> float:
    """Angle of an image vector (pixels, y down) counter-clockwise from image right, in [0, 360)."""
    return math.degrees(math.atan2(-float(vector_px[1]), float(vector_px[0]))) % 360.0


def finger_curl_deg(points: FloatArray, joints: tuple[int, int, int, int]) -> float:
    """Sum of the flexion angles at MCP, PIP and DIP of one finger."""
    wrist = points[Landmark.WRIST]
    mcp, pip, dip, tip = (points[j] for j in joints)
    return (
        _angle_between(mcp - wrist, pip - mcp)
        + _angle_between(pip - mcp, dip - pip)
        + _angle_between(dip - pip, tip - dip)
    )


def _palm_frame(points: FloatArray) -> tuple[FloatArray, float]:
    """Unit vector across the palm towards the thumb side, and the palm length."""
    along = points[Landmark.MIDDLE_MCP] - points[Landmark.WRIST]
    palm_length = float(np.linalg.norm(along))
    if palm_length < _MIN_LENGTH:
        raise ValueError("HandLandmarks: degenerate hand (wrist and middle MCP coincide)")
    along = along / palm_length
    across = points[Landmark.INDEX_MCP] - points[Landmark.PINKY_MCP]
    across = across - float(np.dot(across, along)) * along
    norm = float(np.linalg.norm(across))
    if norm < _MIN_LENGTH:
        raise ValueError("HandLandmarks: degenerate hand (index and pinky MCP coincide)")
    return across / norm, palm_length


def shape_geometry(points: FloatArray) -> ShapeGeometry:
    """Finger curls and thumb position of one (21, 3) landmark set, in any length unit.

    Raises:
        ValueError: when the points are degenerate (no palm to measure against).
    """
    across, palm_length = _palm_frame(points)
    thumb_tip = points[Landmark.THUMB_TIP]
    thumb_out = float(np.dot(thumb_tip - points[Landmark.INDEX_MCP], across))
    thumb_gap = min(float(np.linalg.norm(thumb_tip - points[p])) for p in _THUMB_REST_POINTS)
    curls = [finger_curl_deg(points, joints) for joints in FINGER_JOINTS]
    return ShapeGeometry(
        curl_deg=(curls[0], curls[1], curls[2], curls[3]),
        thumb_out=thumb_out / palm_length,
        thumb_gap=thumb_gap / palm_length,
    )


def compute_features(hand: HandLandmarks) -> HandFeatures:
    """Measure the features of one hand.

    Raises:
        ValueError: when the landmarks are degenerate (no palm to measure against).
    """
    px = hand.image_px
    index_px = px[Landmark.INDEX_TIP] - px[Landmark.INDEX_MCP]
    palm_px = float(np.linalg.norm(px[Landmark.MIDDLE_MCP] - px[Landmark.WRIST]))
    return HandFeatures(
        shape=shape_geometry(hand.image_px3),
        world=shape_geometry(hand.world),
        thumb_angle_deg=image_angle_deg(px[Landmark.THUMB_TIP] - px[Landmark.THUMB_CMC]),
        index_angle_deg=image_angle_deg(index_px),
        index_length_ratio=float(np.linalg.norm(index_px)) / max(palm_px, _MIN_LENGTH),
        knuckle_angle_deg=image_angle_deg(px[Landmark.INDEX_MCP] - px[Landmark.PINKY_MCP]),
        numbers=shape_numbers(hand.image_px3, hand.world),
    )
