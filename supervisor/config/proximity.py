"""``proximity:`` section: camera model, body-size priors, person tracking and the separation
zones around the robot (owner: proximity work).

The zone radii are either computed with the ISO/TS 15066 speed-and-separation formula
(``mode: iso_ts_15066``, the default) or given explicitly (``mode: explicit``); the resolved
values come from :func:`supervisor.core.zones.separation_distances`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from pydantic import Field, model_validator

from supervisor.config.base import StrictModel


class ZoneMode(StrEnum):
    """How the protective and warning distances are obtained."""

    ISO_TS_15066 = "iso_ts_15066"  # computed from the separation terms below
    EXPLICIT = "explicit"  # protective_distance_m / warning_distance_m as given


class SeparationConfig(StrictModel):
    """Terms of the ISO/TS 15066 protective separation distance Sp = Sh + Sr + Ss + C + Zd + Zr.

    Sh = human_speed * (Tr + Ts), Sr = robot_max_speed * Tr, Ss = robot_max_speed² / (2 * decel),
    with reaction time Tr = pipeline latency + control period + bus latency and stopping time
    Ts = robot_max_speed / decel.
    """

    human_speed_mps: float = Field(
        default=1.6, gt=0.0, le=5.0,
        description="Speed of an approaching person (ISO 13855 walking speed: 1.6 m/s).",
    )
    pipeline_latency_s: float = Field(
        default=0.2, ge=0.0, le=2.0,
        description="Measured capture-to-evidence latency of the perception pipeline, the older of "
        "hands and person distances (p99). Default from `bench --paced 30` on the 1280x720 walking "
        "clip, 2 cores: 0.114 s quiet, 0.138 s beside two CPU hogs, plus margin (docs/performance.md). "
        "Measure on the target: check-config --bench.",
    )
    control_period_s: float = Field(
        default=0.02, gt=0.0, le=1.0,
        description="Control loop period (1 / control rate): worst-case wait for the next tick.",
    )
    bus_latency_s: float = Field(
        default=0.005, ge=0.0, le=1.0,
        description="Time from the decision to the drives acting on the stop frame.",
    )
    robot_max_speed_mps: float = Field(
        default=0.5, gt=0.0, le=10.0,
        description="Highest speed of the robot towards a person (largest navigate linear speed).",
    )
    robot_deceleration_mps2: float = Field(
        default=1.0, gt=0.0, le=50.0,
        description="Guaranteed braking deceleration of the robot (quick stop).",
    )
    intrusion_distance_m: float = Field(
        default=0.85, ge=0.0, le=5.0,
        description="C: how far a body part can reach beyond the measured position before "
        "detection (ISO 13855: 0.85 m arm reach).",
    )
    human_uncertainty_m: float = Field(
        default=0.25, ge=0.0, le=5.0,
        description="Zd: position uncertainty of the person measurement.",
    )
    robot_uncertainty_m: float = Field(
        default=0.02, ge=0.0, le=5.0,
        description="Zr: position uncertainty of the robot (odometry, mounting).",
    )


class CameraConfig(StrictModel):
    """Pinhole model of the camera that sees people: intrinsics and, optionally, its mounting."""

    image_width_px: int = Field(
        default=1280, ge=16, le=16384, description="Image width the intrinsics refer to."
    )
    image_height_px: int = Field(
        default=720, ge=16, le=16384, description="Image height the intrinsics refer to."
    )
    focal_length_px: float | None = Field(
        default=None, gt=0.0, le=100000.0,
        description="Focal length in pixels at image_width_px; null: derive from horizontal_fov_deg.",
    )
    horizontal_fov_deg: float | None = Field(
        default=60.0, gt=1.0, lt=179.0,
        description="Horizontal field of view; used when focal_length_px is null.",
    )
    mounting_height_m: float | None = Field(
        default=None, gt=0.0, le=10.0,
        description="Height of the camera above the floor; enables the ground-contact cue "
        "(feet on the floor). null: unknown.",
    )
    pitch_deg: float = Field(
        default=0.0, ge=-90.0, le=90.0,
        description="Downward tilt of the optical axis (positive looks down).",
    )

    @model_validator(mode="after")
    def _one_intrinsic(self) -> CameraConfig:
        if (self.focal_length_px is None) == (self.horizontal_fov_deg is None):
            raise ValueError(
                "give exactly one of focal_length_px and horizontal_fov_deg (set the other to null)"
            )
        return self


class BodyPriors(StrictModel):
    """Typical adult body segment lengths between MediaPipe pose landmarks (metres).

    Values are adult means (mixed sexes) of joint-centre distances from anthropometric tables
    (DIN 33402 / ANSUR II), cross-checked against MediaPipe's own world landmarks.
    """

    shoulder_width_m: float = Field(
        default=0.35, gt=0.05, le=1.0, description="Left to right shoulder joint."
    )
    hip_width_m: float = Field(default=0.24, gt=0.05, le=1.0, description="Left to right hip joint.")
    torso_length_m: float = Field(
        default=0.50, gt=0.1, le=1.5, description="Mid-shoulders to mid-hips."
    )
    upper_arm_m: float = Field(default=0.29, gt=0.05, le=1.0, description="Shoulder to elbow.")
    forearm_m: float = Field(default=0.25, gt=0.05, le=1.0, description="Elbow to wrist.")
    thigh_m: float = Field(default=0.42, gt=0.05, le=1.5, description="Hip to knee.")
    shank_m: float = Field(default=0.41, gt=0.05, le=1.5, description="Knee to ankle.")
    eye_distance_m: float = Field(
        default=0.063, gt=0.01, le=0.2, description="Between the eye centres (pupils)."
    )
    ear_distance_m: float = Field(default=0.15, gt=0.05, le=0.4, description="Ear to ear.")
    ear_to_shoulder_m: float = Field(
        default=0.20, gt=0.05, le=0.5, description="Ear to the shoulder joint of the same side."
    )
    scale_sigma: float = Field(
        default=0.07, ge=0.0, le=0.5,
        description="Relative spread of overall body size between adults; shared by every "
        "cue, so it does not average out.",
    )


class EstimatorConfig(StrictModel):
    """How landmarks become a distance estimate."""

    min_landmark_score: float = Field(
        default=0.5, ge=0.0, le=1.0,
        description="A landmark counts when min(visibility, presence) reaches this.",
    )
    pixel_noise_px: float = Field(
        default=2.0, ge=0.0, le=50.0, description="Landmark position noise (one sigma) in pixels."
    )
    min_foreshortening: float = Field(
        default=0.35, gt=0.0, le=1.0,
        description="A segment seen shorter than this fraction of its 3D length is not used.",
    )


class TrackingConfig(StrictModel):
    """Per-person Kalman tracking of the distance."""

    process_accel_mps2: float = Field(
        default=2.0, gt=0.0, le=50.0,
        description="Random acceleration of a person (process noise of the constant-velocity model).",
    )
    max_coast_s: float = Field(
        default=0.5, ge=0.0, le=10.0,
        description="A person not seen for this long is dropped; until then the track coasts "
        "with growing uncertainty.",
    )
    gate_sigma: float = Field(
        default=4.0, gt=0.0, le=20.0,
        description="A measurement further than this many sigmas from a track does not update it.",
    )
    max_image_jump: float = Field(
        default=0.5, gt=0.0, le=5.0,
        description="Largest move of a person between frames, in bounding-box heights, that "
        "still counts as the same person.",
    )


class ProximityConfig(StrictModel):
    """Zones around the robot, how a proximity stop clears, and how distances are measured."""

    mode: ZoneMode = Field(
        default=ZoneMode.ISO_TS_15066,
        description="iso_ts_15066: compute the protective distance from `separation`; "
        "explicit: use protective_distance_m and warning_distance_m.",
    )
    protective_distance_m: float = Field(
        default=1.2, gt=0.0, le=20.0,
        description="explicit mode: inside this distance a person stops the robot.",
    )
    warning_distance_m: float = Field(
        default=2.5, gt=0.0, le=30.0,
        description="explicit mode: between the protective and this distance the speed scale "
        "falls linearly.",
    )
    warning_margin_m: float = Field(
        default=1.5, gt=0.0, le=20.0,
        description="iso_ts_15066 mode: the warning distance is the protective distance plus this.",
    )
    min_speed_scale: float = Field(
        default=0.2, ge=0.0, le=1.0, description="Speed scale at the protective distance."
    )
    auto_clear_after_s: float | None = Field(
        default=None, ge=0.0, le=600.0,
        description="A proximity stop clears by itself after the zone was empty this long; "
        "null: it needs a reset like any other e-stop.",
    )
    lost_in_zone_timeout_s: float | None = Field(
        default=None, ge=0.0, le=600.0,
        description="A person lost from view inside the protective zone counts as still there "
        "until seen outside it, or (if set) until nobody was seen for this long.",
    )
    separation: SeparationConfig = Field(
        default_factory=SeparationConfig, description="ISO/TS 15066 terms (iso_ts_15066 mode)."
    )
    camera: CameraConfig = Field(default_factory=CameraConfig, description="Camera model.")
    body: BodyPriors = Field(default_factory=BodyPriors, description="Anthropometric priors.")
    estimator: EstimatorConfig = Field(
        default_factory=EstimatorConfig, description="Distance estimator settings."
    )
    tracking: TrackingConfig = Field(
        default_factory=TrackingConfig, description="Per-person distance tracking."
    )

    @model_validator(mode="after")
    def _warning_beyond_protective(self) -> ProximityConfig:
        if self.mode is ZoneMode.EXPLICIT and self.warning_distance_m <= self.protective_distance_m:
            raise ValueError(
                f"warning_distance_m ({self.warning_distance_m}) must be greater than "
                f"protective_distance_m ({self.protective_distance_m})"
            )
        return self


# the ISO/TS 15066 formula is what the separation terms mean: here, so that the validator (which
# cross-checks explicit zones against it) and the core's zone policy use the same one
@dataclass(frozen=True, slots=True)
class SeparationTerms:
    """The ISO/TS 15066 terms in metres (reaction and stopping times in seconds)."""

    reaction_time_s: float  # Tr = pipeline latency + control period + bus latency
    stopping_time_s: float  # Ts = v_r / a
    human_m: float  # Sh = v_h * (Tr + Ts)
    robot_reaction_m: float  # Sr = v_r * Tr
    robot_stopping_m: float  # Ss = v_r² / (2a)
    intrusion_m: float  # C
    human_uncertainty_m: float  # Zd
    robot_uncertainty_m: float  # Zr

    @property
    def total_m(self) -> float:
        """Sp, the protective separation distance."""
        return (
            self.human_m
            + self.robot_reaction_m
            + self.robot_stopping_m
            + self.intrusion_m
            + self.human_uncertainty_m
            + self.robot_uncertainty_m
        )


def separation_terms(cfg: SeparationConfig) -> SeparationTerms:
    """The ISO/TS 15066 speed-and-separation terms for the configured robot and pipeline."""
    reaction = cfg.pipeline_latency_s + cfg.control_period_s + cfg.bus_latency_s
    v_r = cfg.robot_max_speed_mps
    stopping = v_r / cfg.robot_deceleration_mps2
    return SeparationTerms(
        reaction_time_s=reaction,
        stopping_time_s=stopping,
        human_m=cfg.human_speed_mps * (reaction + stopping),
        robot_reaction_m=v_r * reaction,
        robot_stopping_m=v_r * v_r / (2.0 * cfg.robot_deceleration_mps2),
        intrusion_m=cfg.intrusion_distance_m,
        human_uncertainty_m=cfg.human_uncertainty_m,
        robot_uncertainty_m=cfg.robot_uncertainty_m,
    )
