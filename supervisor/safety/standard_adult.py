"""A standard adult placed in front of the camera model and projected by it (pure).

The body is a stick figure whose segments have exactly the lengths of ``BodyPriors`` (times
``scale``); landmarks that project outside the image get presence 0, as MediaPipe reports
points it only guesses. Optional Gaussian noise on pixels and world landmarks (seeded: the same
call gives the same landmarks). The envelope (:mod:`supervisor.safety.person_check`) reads such
a person back through the real estimator; the proximity tests use it to know the true distance.
"""


from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from supervisor.config.proximity import BodyPriors
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.landmarks import PoseLandmark as L
from supervisor.proximity.landmarks import PoseLandmarks

Points = npt.NDArray[np.float64]


def body_points(priors: BodyPriors, scale: float = 1.0, arm_bend_deg: float = 20.0) -> Points:
    """33 landmarks in metres, body frame: origin mid-hips, x to the person's left, y down, z to
    the person's back (a person facing the camera has its left on image right)."""
    p = np.zeros((33, 3))
    sw, hw, tl = priors.shoulder_width_m, priors.hip_width_m, priors.torso_length_m
    p[L.LEFT_HIP], p[L.RIGHT_HIP] = (hw / 2, 0, 0), (-hw / 2, 0, 0)
    p[L.LEFT_SHOULDER], p[L.RIGHT_SHOULDER] = (sw / 2, -tl, 0), (-sw / 2, -tl, 0)
    bend = math.radians(arm_bend_deg)
    for side, sign in (("LEFT", 1.0), ("RIGHT", -1.0)):
        sh = p[L[f"{side}_SHOULDER"]]
        elbow = sh + priors.upper_arm_m * np.array([sign * 0.1, 1.0, 0.0]) / math.hypot(0.1, 1.0)
        wrist = elbow + priors.forearm_m * np.array([0.0, math.cos(bend), -math.sin(bend)])
        p[L[f"{side}_ELBOW"]], p[L[f"{side}_WRIST"]] = elbow, wrist
        for name, off in (("PINKY", (sign * 0.02, 0.08, 0)), ("INDEX", (0, 0.09, -0.01)),
                          ("THUMB", (-sign * 0.02, 0.05, -0.02))):
            p[L[f"{side}_{name}"]] = wrist + np.array(off)
        hip = p[L[f"{side}_HIP"]]
        knee = hip + np.array([0, priors.thigh_m, 0])
        ankle = knee + np.array([0, priors.shank_m, 0])
        p[L[f"{side}_KNEE"]], p[L[f"{side}_ANKLE"]] = knee, ankle
        p[L[f"{side}_HEEL"]] = ankle + np.array([0, 0.06, 0.05])
        p[L[f"{side}_FOOT_INDEX"]] = ankle + np.array([0, 0.07, -0.15])
        # ears above the shoulder joints so that ear-to-shoulder has its prior length
        ear_x = priors.ear_distance_m / 2
        ear_up = np.sqrt(priors.ear_to_shoulder_m**2 - (sw / 2 - ear_x) ** 2)
        eye = np.array([sign * priors.eye_distance_m / 2, -tl - ear_up - 0.02, -0.08])
        p[L[f"{side}_EYE"]] = eye
        p[L[f"{side}_EYE_INNER"]] = eye - np.array([sign * 0.012, 0, 0])
        p[L[f"{side}_EYE_OUTER"]] = eye + np.array([sign * 0.012, 0, 0])
        p[L[f"{side}_EAR"]] = (sign * ear_x, -tl - ear_up, 0.0)
    p[L.NOSE] = (0, -tl - ear_up + 0.02, -0.11)
    mouth_y = -tl - ear_up + 0.07
    p[L.MOUTH_LEFT], p[L.MOUTH_RIGHT] = (0.025, mouth_y, -0.09), (-0.025, mouth_y, -0.09)
    return p * scale


def torso_centre(points: Points) -> Points:
    centre: Points = points[[L.LEFT_SHOULDER, L.RIGHT_SHOULDER, L.LEFT_HIP, L.RIGHT_HIP]].mean(axis=0)
    return centre


def project_person(
    camera: CameraGeometry,
    priors: BodyPriors,
    distance_m: float,
    *,
    yaw_deg: float = 0.0,
    bearing_deg: float = 0.0,
    torso_height_m: float = 0.0,
    scale: float = 1.0,
    pixel_noise_px: float = 0.0,
    world_noise_m: float = 0.0,
    with_world: bool = True,
    hide_below_hips: bool = False,
    rng: np.random.Generator | None = None,
) -> PoseLandmarks:
    """Landmarks of a person whose torso centre is ``distance_m`` away horizontally.

    ``yaw_deg`` turns the person about the vertical (90: left side towards the camera);
    ``bearing_deg`` puts them off the optical axis (positive: image right);
    ``torso_height_m`` is the torso centre's height above the camera (level frame).
    """
    rng = rng or np.random.default_rng(0)
    body = body_points(priors, scale)
    yaw = math.radians(yaw_deg)
    rot = np.array([[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]])
    # A person facing the camera: body x (their left) is camera +x, body z (their back) is +z.
    body_cam = body @ rot.T
    bearing = math.radians(bearing_deg)
    centre_level = np.array(
        [distance_m * math.sin(bearing), -torso_height_m, distance_m * math.cos(bearing)]
    )
    level = body_cam - torso_centre(body_cam) + centre_level
    # Level frame to camera frame (camera pitched down by pitch_rad).
    th = camera.pitch_rad
    cam = np.empty_like(level)
    cam[:, 0] = level[:, 0]
    cam[:, 1] = level[:, 1] * math.cos(th) - level[:, 2] * math.sin(th)
    cam[:, 2] = level[:, 1] * math.sin(th) + level[:, 2] * math.cos(th)
    w, h = camera.width_px, camera.height_px
    f = camera.focal_px
    u = f * cam[:, 0] / cam[:, 2] + w / 2 + rng.normal(0, pixel_noise_px, 33)
    v = f * cam[:, 1] / cam[:, 2] + h / 2 + rng.normal(0, pixel_noise_px, 33)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h) & (cam[:, 2] > 0)
    if hide_below_hips:
        inside &= np.arange(33) < L.LEFT_HIP
    presence = np.where(inside, 0.99, 0.02)
    visibility = presence.copy()
    image = np.stack([u / w, v / h, (cam[:, 2] - cam[:, 2].mean()) / w * f / distance_m], axis=1)
    world = None
    if with_world:
        # MediaPipe's world landmarks are hip-centred but keep the camera's orientation.
        hips = cam[[L.LEFT_HIP, L.RIGHT_HIP]].mean(axis=0)
        world = cam - hips + rng.normal(0, world_noise_m, (33, 3))
    return PoseLandmarks.from_arrays(
        image, visibility, presence=presence, world=world, image_width=w, image_height=h
    )
