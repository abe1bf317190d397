"""Face zones of the people the pose model found (the classifier refuses motion on a face)."""

from __future__ import annotations

from collections.abc import Sequence

from supervisor.gestures.face import FaceZone, face_zone
from supervisor.proximity.landmarks import PoseLandmarks


def face_zones(poses: Sequence[PoseLandmarks]) -> tuple[FaceZone, ...]:
    """One zone per person whose face is visible."""
    zones = []
    for pose in poses:
        points = [(x * pose.image_width, y * pose.image_height) for x, y, _ in pose.image]
        zone = face_zone(points, pose.visibility)
        if zone is not None:
            zones.append(zone)
    return tuple(zones)
