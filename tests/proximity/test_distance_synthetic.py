"""The distance model on landmark sets built from known geometry (see ``synthetic_pose``)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic_pose import project_person

from supervisor.config.proximity import CameraConfig, ProximityConfig
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.distance import estimate_person_distance
from supervisor.proximity.landmarks import PoseLandmarks

CFG = ProximityConfig()
CAMERA = CameraGeometry.from_config(CFG.camera)  # 1280x720, 60° horizontal FOV
DISTANCES = [float(d) for d in np.arange(1.0, 6.01, 0.5)]

# (name, keyword arguments of project_person). Noise is what MediaPipe shows on still people:
# about 1.5 px on image landmarks and 2 cm on world landmarks.
POSES = {
    "frontal": {},
    "sideways": {"yaw_deg": 90.0},
    "turned_45": {"yaw_deg": -45.0},
    "back_to_camera": {"yaw_deg": 180.0},
    "upper_body_only": {"hide_below_hips": True},
    "off_axis_25deg": {"bearing_deg": 25.0},
    "noisy_frontal": {"pixel_noise_px": 1.5, "world_noise_m": 0.02},
    "noisy_sideways": {"yaw_deg": 90.0, "pixel_noise_px": 1.5, "world_noise_m": 0.02},
    "person_5pct_taller": {"scale": 1.05},
    "person_5pct_smaller": {"scale": 0.95},
}


def _relative_error(pose: PoseLandmarks, truth: float, camera: CameraGeometry = CAMERA) -> float:
    est = estimate_person_distance(pose, camera, CFG.body, CFG.estimator)
    assert est is not None
    return (est.distance_m - truth) / truth


@pytest.mark.parametrize("distance", DISTANCES)
@pytest.mark.parametrize("pose_name", POSES)
def test_error_within_10_percent_from_1_to_6_m(pose_name: str, distance: float) -> None:
    pose = project_person(CAMERA, CFG.body, distance, rng=np.random.default_rng(7), **POSES[pose_name])
    assert abs(_relative_error(pose, distance)) <= 0.10


def test_close_person_shows_only_head_and_shoulders() -> None:
    # A camera at face height: at 1 m the 720-px-high image holds ±0.33 m around its axis, so
    # with the torso centre 0.35 m below it the hips (0.6 m below) are out of frame.
    pose = project_person(CAMERA, CFG.body, 1.0, torso_height_m=-0.35)
    est = estimate_person_distance(pose, CAMERA, CFG.body, CFG.estimator)
    assert est is not None
    assert "hips" not in est.cues_used and "thigh" not in est.cues_used
    assert abs(est.distance_m - 1.0) <= 0.10


def test_sideways_person_does_not_use_edge_on_segments() -> None:
    pose = project_person(CAMERA, CFG.body, 3.0, yaw_deg=90.0)
    est = estimate_person_distance(pose, CAMERA, CFG.body, CFG.estimator)
    assert est is not None
    assert "shoulders" not in est.cues_used and "hips" not in est.cues_used
    assert "torso" in est.cues_used


def test_without_world_landmarks_a_turned_person_reads_far_not_near() -> None:
    # Without the 3D orientation a shortened segment can only make the person look farther
    # (the known weakness of that fallback), and the uncertainty is wider than with them.
    for distance in DISTANCES:
        kwargs = {"yaw_deg": 70.0, "rng": np.random.default_rng(1)}
        blind = estimate_person_distance(
            project_person(CAMERA, CFG.body, distance, with_world=False, **kwargs), CAMERA, CFG.body
        )
        seeing = estimate_person_distance(
            project_person(CAMERA, CFG.body, distance, **kwargs), CAMERA, CFG.body
        )
        assert blind is not None and seeing is not None
        assert blind.distance_m >= 0.95 * distance
        assert blind.sigma_m / blind.distance_m > seeing.sigma_m / seeing.distance_m


def test_uncertainty_covers_the_error_and_grows_with_distance() -> None:
    rng = np.random.default_rng(3)
    sigmas = []
    for distance in DISTANCES:
        pose = project_person(CAMERA, CFG.body, distance, pixel_noise_px=1.5, world_noise_m=0.02, rng=rng)
        est = estimate_person_distance(pose, CAMERA, CFG.body, CFG.estimator)
        assert est is not None
        assert abs(est.distance_m - distance) <= 3.0 * est.sigma_m
        sigmas.append(est.sigma_m)
    assert sigmas == sorted(sigmas)


@pytest.mark.parametrize("distance", [2.0, 4.0, 6.0])
def test_ground_contact_cue_with_known_mounting(distance: float) -> None:
    camera = CameraGeometry.from_config(CameraConfig(mounting_height_m=1.0, pitch_deg=10.0))
    # Torso centre 1.145 m above the floor puts the synthetic feet on it.
    pose = project_person(camera, CFG.body, distance, torso_height_m=0.145)
    est = estimate_person_distance(pose, camera, CFG.body, CFG.estimator)
    assert est is not None
    assert "ground_contact" in est.cues_used
    ground = next(c for c in est.cues if c.name == "ground_contact")
    assert abs(ground.distance_m - distance) / distance <= 0.05
    assert abs(est.distance_m - distance) / distance <= 0.10


def test_resized_image_keeps_the_distance() -> None:
    # The configured intrinsics refer to 1280 px; the same view delivered at 640 px must agree.
    small = CameraGeometry(CAMERA.focal_px / 2.0, 640, 360)
    pose = project_person(small, CFG.body, 3.0)
    assert abs(_relative_error(pose, 3.0)) <= 0.05


def test_degenerate_pose_gives_no_estimate() -> None:
    pose = PoseLandmarks.from_arrays(
        np.full((33, 3), 0.5), np.ones(33), world=np.zeros((33, 3)), image_width=640, image_height=480
    )
    assert estimate_person_distance(pose, CAMERA, CFG.body, CFG.estimator) is None


@settings(max_examples=300, deadline=None)
@given(
    distance=st.floats(1.0, 6.0),
    yaw=st.floats(-180.0, 180.0),
    bearing=st.floats(-25.0, 25.0),
    height=st.floats(-0.4, 0.4),
)
def test_any_noise_free_geometry_within_10_percent(
    distance: float, yaw: float, bearing: float, height: float
) -> None:
    # Any orientation, off-axis position and camera height (cropping head-and-shoulders views).
    pose = project_person(
        CAMERA, CFG.body, distance, yaw_deg=yaw, bearing_deg=bearing, torso_height_m=height
    )
    assert abs(_relative_error(pose, distance)) <= 0.10


def test_noisy_random_geometry_p99_within_10_percent() -> None:
    rng = np.random.default_rng(11)
    errors = []
    for _ in range(400):
        distance = rng.uniform(1.0, 6.0)
        pose = project_person(
            CAMERA, CFG.body, distance, yaw_deg=rng.uniform(-180, 180), bearing_deg=rng.uniform(-25, 25),
            torso_height_m=rng.uniform(-0.4, 0.4), pixel_noise_px=1.5, world_noise_m=0.02, rng=rng,
        )
        errors.append(abs(_relative_error(pose, distance)))
    assert np.percentile(errors, 99) <= 0.10
    assert np.median(errors) <= 0.02
