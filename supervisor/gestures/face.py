"""Where faces are in the frame, so a finger at the mouth or a hand on the chin commands nothing.

An index finger on the lips ("shush"), a finger on the chin or a hand resting on the face can look
exactly like pointing or a fist to a hand-shape classifier. The pose model sees the face: a
:class:`FaceZone` is the mouth and the width of the face, in pixels. A hand *touches* a face
(:func:`touches_face`) when

- it is at about the face's depth: its palm (wrist to middle MCP, in 3D so that a palm seen
  edge-on keeps its length) is 0.4-1.1 face widths long in the image (a hand
  held well in front of the face, nearer the camera, looks larger; a spurious "face" the pose
  model finds in a close-up of a hand is far too small), and
- its index tip lies within ``tip_face_widths`` of the mouth (shush, a finger on the lips or
  chin), or its centre within ``centre_face_widths`` (a hand on the mouth or chin).

A thumbs up held beside the chin is not touching it: only the index tip and the hand's centre
count, not the thumb. The classifier then refuses the motion gestures (pointing, fist, thumbs
up) of that hand (see :func:`supervisor.gestures.classifier.classify_hand`).

Pure: the perception edge builds zones from the pose's face landmarks with :func:`face_zone`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from supervisor.gestures.landmarks import HandLandmarks, Landmark

#: Pose (BlazePose) face landmark indices used here.
NOSE, LEFT_EYE_OUTER, RIGHT_EYE_OUTER, LEFT_EAR, RIGHT_EAR, MOUTH_LEFT, MOUTH_RIGHT = 0, 3, 6, 7, 8, 9, 10

#: Palm length / face width of a hand at the face's depth (adult palm ~0.1 m, face ~0.15 m).
PALM_PER_FACE = (0.4, 1.1)


@dataclass(frozen=True, slots=True)
class FaceZone:
    """One visible face: the mouth's centre and the face's width, in image pixels."""

    mouth_px: tuple[float, float]
    width_px: float

    def distance(self, point_px: Sequence[float]) -> float:
        """Distance of a point from the mouth, in face widths."""
        return math.dist(self.mouth_px, (float(point_px[0]), float(point_px[1]))) / self.width_px


def face_zone(
    points_px: Sequence[Sequence[float]],
    visibility: Sequence[float],
    *,
    min_visibility: float = 0.5,
) -> FaceZone | None:
    """The zone of one person from their 33 pose landmarks in pixels; ``None`` when no face shows.

    The face width is the larger of the ear-to-ear distance and 1.6 eye-corner distances (a face
    turned sideways hides one ear), never less than 2.5 mouth widths.
    """
    if min(visibility[NOSE], visibility[MOUTH_LEFT], visibility[MOUTH_RIGHT]) < min_visibility:
        return None
    p = [np.asarray(points_px[i][:2], dtype=np.float64) for i in range(11)]
    mouth = (p[MOUTH_LEFT] + p[MOUTH_RIGHT]) / 2.0
    width = max(
        float(np.linalg.norm(p[LEFT_EAR] - p[RIGHT_EAR])),
        1.6 * float(np.linalg.norm(p[LEFT_EYE_OUTER] - p[RIGHT_EYE_OUTER])),
        2.5 * float(np.linalg.norm(p[MOUTH_LEFT] - p[MOUTH_RIGHT])),
    )
    if width <= 0.0:
        return None
    return FaceZone((float(mouth[0]), float(mouth[1])), width)


def touches_face(
    hand: HandLandmarks,
    zones: Sequence[FaceZone],
    *,
    tip_face_widths: float = 0.45,
    centre_face_widths: float = 0.5,
) -> bool:
    """Whether ``hand`` is on one of the faces (see the module docstring)."""
    px, px3 = hand.image_px, hand.image_px3
    palm = float(np.linalg.norm(px3[Landmark.MIDDLE_MCP] - px3[Landmark.WRIST]))
    for zone in zones:
        if not PALM_PER_FACE[0] <= palm / zone.width_px <= PALM_PER_FACE[1]:
            continue
        if (zone.distance(px[Landmark.INDEX_TIP]) <= tip_face_widths
                or zone.distance(px.mean(axis=0)) <= centre_face_widths):
            return True
    return False
