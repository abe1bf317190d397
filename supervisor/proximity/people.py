"""From the poses of one frame to per-person observations for the tracker (pure).

This is what the perception pipeline (and ``detect``) call per frame::

    camera = CameraGeometry.from_config(cfg.proximity.camera)
    observations = observe_people(poses, camera, cfg.proximity)
    tracked = tracker.update(observations, frame.t_capture)
    persons = tuple(p.evidence() for p in tracked)  # -> TickInputs.persons
"""

from __future__ import annotations

from supervisor.config.proximity import ProximityConfig
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.distance import estimate_person_distance
from supervisor.proximity.landmarks import PoseLandmarks
from supervisor.proximity.tracker import PersonObservation


def observe_person(
    pose: PoseLandmarks, camera: CameraGeometry, cfg: ProximityConfig
) -> PersonObservation | None:
    """Distance, box and score of one detected person; ``None`` when it cannot be ranged."""
    estimate = estimate_person_distance(pose, camera, cfg.body, cfg.estimator)
    if estimate is None:
        return None
    score = sum(pose.visibility) / len(pose.visibility)
    return PersonObservation(estimate, pose.bbox_px(cfg.estimator.min_landmark_score), score)


def observe_people(
    poses: tuple[PoseLandmarks, ...], camera: CameraGeometry, cfg: ProximityConfig
) -> tuple[PersonObservation, ...]:
    """Observations of every person in a frame that could be ranged.

    A pose without any measurable body segment is left out; with MediaPipe's 33 landmarks that
    takes a degenerate pose (all points on one spot).
    """
    return tuple(o for p in poses if (o := observe_person(p, camera, cfg)) is not None)
