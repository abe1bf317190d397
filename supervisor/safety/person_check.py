"""Can the configured camera model and body priors range a person? Checked by projection (pure).

A standard adult (the default :class:`~supervisor.config.proximity.BodyPriors`: DIN 33402 /
ANSUR II means, independent of what the config says) stands facing the camera, torso centre at
camera height, at 1 m and at the protective separation distance. Each is projected through the
configured camera model (:mod:`supervisor.safety.standard_adult`) and read back through the real
estimator (:func:`~supervisor.proximity.distance.estimate_person_distance`) with the configured
priors. A camera model the real camera does not match (a 1.1° field of view, a focal length of
100 000 px) puts the person outside the image or makes them a dot; priors that are not an
adult's read the distance wrong by their ratio. Either makes a near person "clear".
"""

from __future__ import annotations

from dataclasses import dataclass

from supervisor.config.perception import PoseConfig
from supervisor.config.proximity import BodyPriors, ProximityConfig
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.distance import estimate_person_distance
from supervisor.proximity.landmarks import PoseLandmark
from supervisor.safety.standard_adult import project_person

STANDARD_ADULT = BodyPriors()
# read back within this fraction of the true distance: the adult spread of body size is 7 %
# (one sigma, body.scale_sigma); more than 10 % off for the standard adult means the priors or
# the camera model do not describe this camera and adults
DISTANCE_TOLERANCE = 0.10
# the pose model must see a person at all: shoulders at least this wide at its input width
MIN_SHOULDER_PX = 20.0
NEAR_M = 1.0
_TORSO = (PoseLandmark.LEFT_SHOULDER, PoseLandmark.RIGHT_SHOULDER, PoseLandmark.LEFT_HIP,
          PoseLandmark.RIGHT_HIP)  # fmt: skip


@dataclass(frozen=True, slots=True)
class Sighting:
    """The standard adult at ``true_m``, as the configured camera and estimator see them."""

    true_m: float
    read_m: float | None  # None: not ranged at all
    sigma_m: float | None
    torso_in_image: bool
    shoulder_px: float  # at the pose model's input width

    @property
    def error(self) -> float | None:
        return None if self.read_m is None else (self.read_m - self.true_m) / self.true_m

    def problem(self) -> str | None:
        """Why this sighting fails the check, or ``None``."""
        if not self.torso_in_image:
            return (f"a standard adult at {self.true_m:.2f} m does not fit in the image (shoulders and "
                    "hips outside it): the camera model cannot be this camera's")  # fmt: skip
        if self.shoulder_px < MIN_SHOULDER_PX:
            return (f"a standard adult at {self.true_m:.2f} m is {self.shoulder_px:.1f} px across the "
                    f"shoulders at the pose model's input (at least {MIN_SHOULDER_PX:g} px to be detected)")
        err = self.error
        if err is None or abs(err) > DISTANCE_TOLERANCE:
            read = "not ranged" if self.read_m is None else f"read as {self.read_m:.2f} m"
            return (f"a standard adult at {self.true_m:.2f} m is {read} (at most "
                    f"{DISTANCE_TOLERANCE:.0%} off): a near person can read as clear")
        return None


def sight(proximity: ProximityConfig, pose: PoseConfig, true_m: float) -> Sighting:
    """Project the standard adult at ``true_m`` and read the distance back."""
    camera = CameraGeometry.from_config(proximity.camera)
    landmarks = project_person(camera, STANDARD_ADULT, true_m)
    px = landmarks.pixels()
    w, h = camera.width_px, camera.height_px
    inside = all(0.0 <= px[i][0] < w and 0.0 <= px[i][1] < h for i in _TORSO)
    input_w = pose.input_width_px if pose.input_width_px is not None else w
    shoulder_px = camera.focal_for(min(input_w, w)) * STANDARD_ADULT.shoulder_width_m / true_m
    est = estimate_person_distance(landmarks, camera, proximity.body, proximity.estimator)
    return Sighting(
        true_m, None if est is None else est.distance_m, None if est is None else est.sigma_m,
        inside, shoulder_px,
    )  # fmt: skip
