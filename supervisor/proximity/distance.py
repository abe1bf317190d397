"""Metric distance of one person from pose landmarks and a pinhole camera (pure).

Each *cue* is a body segment of known typical length (shoulder width, torso, thigh, ear to
shoulder, ...). Seen at depth ``Z`` by a camera of focal length ``f`` (pixels), a segment of
length ``L`` whose direction makes it appear shortened to a fraction ``r`` of its length spans
``l = f * L * r / Z`` pixels, so ``Z = f * L * r / l``. The foreshortening ``r`` comes from
MediaPipe's world landmarks, which are metric, 3D and (we assume) oriented like the camera:
``r = |w_xy - ray * w_z| / |w|`` for the segment's world vector ``w`` and the normalised image
ray ``(x/z, y/z)`` through its midpoint (first-order perspective: off the axis, depth extent
shows in the image too). That keeps a person turned sideways (shoulders seen edge-on) from
looking far away, which is the dangerous direction of the error; segments shortened below
``estimator.min_foreshortening`` are not used. The world landmarks also say how far in front of
the torso a segment lies (the eyes are nearer than the hips), which is corrected for.

Cues are combined by inverse-variance weighting of ``log Z`` over the visible ones (after
rejecting cues more than three sigmas from the rest), so the estimate works with only the upper
body in view. Each cue's relative uncertainty has these parts: its own prior spread, pixel noise
relative to its length in pixels, and world-landmark noise amplified by foreshortening. Body
size varies between people as a whole (a tall person is tall in every segment), so
``body.scale_sigma`` is added once to the combined uncertainty instead of averaging out. With a
known mounting height the feet's contact with the floor adds a cue independent of body size.

``distance_m`` is the horizontal distance from the camera to the person's torso centre.
Known weakness: the priors are adults'; a child reads farther than they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from supervisor.config.proximity import BodyPriors, EstimatorConfig
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.landmarks import FloatArray, PoseLandmark, PoseLandmarks

_L = PoseLandmark


@dataclass(frozen=True, slots=True)
class _Cue:
    """A body segment: one or two sides, each a pair of landmark groups (a group is averaged)."""

    name: str
    prior: str  # attribute of BodyPriors
    sides: tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]
    prior_sigma: float  # relative spread of this segment beyond the overall body scale
    depth_noise: float  # world-landmark depth error relative to the segment length


# Left and right limbs share one prior (people are nearly symmetric): they are the two sides of
# one cue, so their common prior error is counted once.
_CUES: tuple[_Cue, ...] = (
    _Cue("torso", "torso_length_m",
         (((_L.LEFT_SHOULDER,), (_L.LEFT_HIP,)), ((_L.RIGHT_SHOULDER,), (_L.RIGHT_HIP,))),
         0.05, 0.15),
    _Cue("shoulders", "shoulder_width_m", (((_L.LEFT_SHOULDER,), (_L.RIGHT_SHOULDER,)),), 0.06, 0.20),
    _Cue("hips", "hip_width_m", (((_L.LEFT_HIP,), (_L.RIGHT_HIP,)),), 0.09, 0.25),
    _Cue("upper_arm", "upper_arm_m",
         (((_L.LEFT_SHOULDER,), (_L.LEFT_ELBOW,)), ((_L.RIGHT_SHOULDER,), (_L.RIGHT_ELBOW,))),
         0.08, 0.30),
    _Cue("forearm", "forearm_m",
         (((_L.LEFT_ELBOW,), (_L.LEFT_WRIST,)), ((_L.RIGHT_ELBOW,), (_L.RIGHT_WRIST,))),
         0.09, 0.30),
    _Cue("thigh", "thigh_m",
         (((_L.LEFT_HIP,), (_L.LEFT_KNEE,)), ((_L.RIGHT_HIP,), (_L.RIGHT_KNEE,))),
         0.06, 0.25),
    _Cue("shank", "shank_m",
         (((_L.LEFT_KNEE,), (_L.LEFT_ANKLE,)), ((_L.RIGHT_KNEE,), (_L.RIGHT_ANKLE,))),
         0.06, 0.25),
    # Ear to shoulder runs mostly upright, so it survives a person turned sideways when the
    # shoulder line is edge-on; the head's posture makes it a loose prior.
    _Cue("neck", "ear_to_shoulder_m",
         (((_L.LEFT_EAR,), (_L.LEFT_SHOULDER,)), ((_L.RIGHT_EAR,), (_L.RIGHT_SHOULDER,))),
         0.15, 0.30),
    _Cue("eyes", "eye_distance_m", (((_L.LEFT_EYE,), (_L.RIGHT_EYE,)),), 0.07, 0.40),
    _Cue("ears", "ear_distance_m", (((_L.LEFT_EAR,), (_L.RIGHT_EAR,)),), 0.08, 0.40),
)

# Without world landmarks the orientation of a segment is unknown: assume it faces the camera
# and widen the uncertainty (a shortened segment then reads too far, never too near).
_UNKNOWN_ORIENTATION_SIGMA = 0.35
_OUTLIER_SIGMAS = 3.0
_MIN_DEPTH_M = 0.05
# Last resort when no landmark passes min_landmark_score: every landmark counts, MediaPipe's
# guesses for points outside the frame included, each widened by 1/sqrt(max(score, this)).
_FALLBACK_MIN_SCORE = 0.0
_MIN_SCORE_WEIGHT = 0.01
_WORLD_DEPTH_NOISE_M = 0.03  # MediaPipe world landmark depth error, absolute
_WORLD_NOISE_M = 0.01  # MediaPipe world landmark error per coordinate, absolute
_TORSO_POINTS = (_L.LEFT_SHOULDER, _L.RIGHT_SHOULDER, _L.LEFT_HIP, _L.RIGHT_HIP)
_FOOT_POINTS = (_L.LEFT_HEEL, _L.RIGHT_HEEL, _L.LEFT_FOOT_INDEX, _L.RIGHT_FOOT_INDEX)
_GROUND_HEIGHT_SIGMA_M = 0.03  # mounting height and foot-landmark height above the floor
_GROUND_PITCH_SIGMA_RAD = math.radians(1.0)
_MIN_GROUND_DROP = 0.02  # rays closer than this to the horizon say nothing about distance


@dataclass(frozen=True, slots=True)
class CueEstimate:
    """What one cue says: horizontal distance and its relative uncertainty (one sigma)."""

    name: str
    distance_m: float
    sigma_rel: float
    used: bool  # False: rejected as an outlier against the other cues


@dataclass(frozen=True, slots=True)
class DistanceEstimate:
    """Distance of one person from the camera.

    Attributes:
        distance_m: horizontal distance from the camera to the torso centre.
        sigma_m: one-sigma uncertainty of ``distance_m``.
        cues: every cue that could be measured, used or rejected.
    """

    distance_m: float
    sigma_m: float
    cues: tuple[CueEstimate, ...]

    @property
    def cues_used(self) -> tuple[str, ...]:
        """Names of the cues that went into the estimate."""
        return tuple(c.name for c in self.cues if c.used)


def _group_point(px: FloatArray, group: tuple[int, ...]) -> FloatArray:
    return np.asarray(px[list(group)].mean(axis=0), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class _View:
    """One pose prepared for measuring: pixels, world points, camera, thresholds."""

    pose: PoseLandmarks
    px: FloatArray
    world: FloatArray | None
    world_centre: FloatArray | None  # torso centre in world coordinates
    camera: CameraGeometry
    focal: float
    est: EstimatorConfig
    min_score: float


def _side_depth(
    view: _View, side: tuple[tuple[int, ...], tuple[int, ...]], length_m: float, cue: _Cue
) -> tuple[float, float] | None:
    """(torso-centre depth, relative measurement sigma) from one side of a cue, or None."""
    score = min(view.pose.score(i) for i in side[0] + side[1])
    if score < view.min_score:
        return None
    a_px, b_px = _group_point(view.px, side[0]), _group_point(view.px, side[1])
    length_px = float(np.linalg.norm(b_px - a_px))
    if length_px <= 1e-6:
        return None
    offset_m = 0.0
    if view.world is not None and view.world_centre is not None:
        a_w, b_w = _group_point(view.world, side[0]), _group_point(view.world, side[1])
        w = b_w - a_w
        full = float(np.linalg.norm(w))
        if full <= 1e-6:
            return None
        # First-order perspective: off the optical axis a segment's depth extent also shows in
        # the image, shifted along the ray through its midpoint.
        mid = (a_px + b_px) / 2.0
        pose = view.pose
        ray = np.array(view.camera.ray(float(mid[0]), float(mid[1]), pose.image_width, pose.image_height))
        ratio = float(np.linalg.norm(w[:2] - ray * w[2])) / full
        if ratio < view.est.min_foreshortening:
            return None
        # Depth noise relative to the segment's length, plus absolute world-landmark noise, which
        # dominates on short segments (eyes, ears).
        orientation_sigma = math.hypot(
            cue.depth_noise * math.sqrt(max(0.0, 1.0 - min(ratio, 1.0) ** 2)),
            _WORLD_NOISE_M * math.sqrt(2.0) / full,
        ) / ratio
        # The segment (e.g. the eyes) need not be at the torso's depth: the world landmarks say
        # how far in front of or behind it it is.
        offset_m = float(np.clip((a_w[2] + b_w[2]) / 2.0 - view.world_centre[2], -0.5, 0.5))
    else:
        ratio = 1.0
        orientation_sigma = _UNKNOWN_ORIENTATION_SIGMA
    depth = view.focal * length_m * ratio / length_px - offset_m
    if depth <= _MIN_DEPTH_M:
        return None
    pixel_sigma = math.sqrt(2.0) * view.est.pixel_noise_px / length_px
    offset_sigma = _WORLD_DEPTH_NOISE_M / depth if offset_m else 0.0
    sigma = math.sqrt(pixel_sigma**2 + orientation_sigma**2 + offset_sigma**2) / math.sqrt(
        max(score, _MIN_SCORE_WEIGHT)
    )
    return depth, sigma


def _cue_depth(view: _View, cue: _Cue, priors: BodyPriors) -> tuple[float, float] | None:
    """(log depth, relative sigma) of one cue: its sides combined, then its prior spread."""
    length_m = float(getattr(priors, cue.prior))
    sides = [s for side in cue.sides if (s := _side_depth(view, side, length_m, cue))]
    if not sides:
        return None
    weights = [1.0 / (sig * sig) for _, sig in sides]
    log_z = sum(w * math.log(z) for w, (z, _) in zip(weights, sides, strict=True)) / sum(weights)
    meas_var = 1.0 / sum(weights)
    return log_z, math.sqrt(meas_var + cue.prior_sigma**2)


def _weighted_log_mean(values: list[tuple[float, float]]) -> tuple[float, float]:
    """Inverse-variance mean of (log value, sigma) pairs and the variance of that mean."""
    weights = [1.0 / (s * s) for _, s in values]
    total = sum(weights)
    return sum(w * v for w, (v, _) in zip(weights, values, strict=True)) / total, 1.0 / total


def _ground_depth(
    pose: PoseLandmarks, px: FloatArray, camera: CameraGeometry, min_score: float
) -> tuple[float, float] | None:
    """(log horizontal distance, relative sigma) of the feet touching the floor, when the
    mounting is known. Standing or sitting, the feet are about under the torso."""
    if camera.mounting_height_m is None:
        return None
    feet = [i for i in _FOOT_POINTS if pose.score(i) >= min_score]
    if not feet:
        return None
    u, v = px[feet].mean(axis=0)
    x, y = camera.ray(float(u), float(v), pose.image_width, pose.image_height)
    pitch = camera.pitch_rad
    drop = y * math.cos(pitch) + math.sin(pitch)  # downward component of the ray (per unit z)
    if drop < _MIN_GROUND_DROP:
        return None
    depth = camera.mounting_height_m / drop
    focal = camera.focal_for(pose.image_width)
    d_drop = math.hypot(
        2.0 * math.cos(pitch) / focal,  # a couple of pixels of foot-landmark error
        _GROUND_PITCH_SIGMA_RAD * abs(math.cos(pitch) - y * math.sin(pitch)),
    )
    sigma = math.hypot(d_drop / drop, _GROUND_HEIGHT_SIGMA_M / camera.mounting_height_m)
    horizontal = depth * math.hypot(x, -y * math.sin(pitch) + math.cos(pitch))
    return math.log(horizontal), sigma


def _horizontal_factor(pose: PoseLandmarks, px: FloatArray, camera: CameraGeometry) -> float:
    """Horizontal distance per unit depth along the ray through the torso centre."""
    visible = [i for i in _TORSO_POINTS if pose.score(i) >= 0.1]
    centre = px[visible].mean(axis=0) if visible else px.mean(axis=0)
    x, y = camera.ray(float(centre[0]), float(centre[1]), pose.image_width, pose.image_height)
    pitch = camera.pitch_rad
    forward = -y * math.sin(pitch) + math.cos(pitch)
    return math.hypot(x, forward)


def estimate_person_distance(
    pose: PoseLandmarks,
    camera: CameraGeometry,
    priors: BodyPriors,
    estimator: EstimatorConfig | None = None,
) -> DistanceEstimate | None:
    """Distance of one person from the camera, with its uncertainty.

    Landmarks scoring below ``estimator.min_landmark_score`` are ignored; when that leaves no
    cue at all, every landmark is used, MediaPipe's guesses outside the frame included, with low
    scores widening the uncertainty (a detected person should not go unranged: a wide sigma
    makes the core treat them as nearer).

    Args:
        pose: the person's landmarks (world landmarks strongly recommended).
        camera: intrinsics (rescaled to the pose's image width) and optional mounting.
        priors: typical body segment lengths.
        estimator: thresholds and noise levels (defaults when ``None``).

    Returns:
        The estimate, or ``None`` when no body segment could be measured at all. A caller must
        not read ``None`` as "nobody there": the person was detected, only not ranged.
    """
    est = estimator or EstimatorConfig()
    px = pose.pixels()
    world = pose.world_array()
    focal = camera.focal_for(pose.image_width)
    factor = _horizontal_factor(pose, px, camera)
    centre = None if world is None else world[list(_TORSO_POINTS)].mean(axis=0)

    named: list[tuple[str, tuple[float, float]]] = []
    for min_score in (est.min_landmark_score, _FALLBACK_MIN_SCORE):
        view = _View(pose, px, world, centre, camera, focal, est, min_score)
        for cue in _CUES:
            got = _cue_depth(view, cue, priors)
            if got is not None:
                named.append((cue.name, got))
        if named:
            break
    ground = _ground_depth(pose, px, camera, est.min_landmark_score)
    if not named and ground is None:
        return None

    used = [True] * len(named)
    if named:
        mean, var = _weighted_log_mean([v for _, v in named])
        # Reject cues far from the others (a misplaced landmark), then re-weight the rest.
        used = [abs(lz - mean) <= _OUTLIER_SIGMAS * math.hypot(s, math.sqrt(var)) for _, (lz, s) in named]
        if not any(used):
            used = [True] * len(named)
        body_mean, body_var = _weighted_log_mean([v for (_, v), u in zip(named, used, strict=True) if u])
        parts = [(body_mean + math.log(factor), math.sqrt(body_var + priors.scale_sigma**2))]
    else:
        parts = []
    cues = [
        CueEstimate(name, math.exp(lz) * factor, s, u)
        for (name, (lz, s)), u in zip(named, used, strict=True)
    ]
    if ground is not None:
        parts.append(ground)
        cues.append(CueEstimate("ground_contact", math.exp(ground[0]), ground[1], True))

    log_distance, log_var = _weighted_log_mean(parts)
    distance = math.exp(log_distance)
    return DistanceEstimate(
        distance_m=distance,
        sigma_m=distance * math.sqrt(log_var),
        cues=tuple(cues),
    )
