"""``perception:`` section: frame source, MediaPipe models, landmark and evidence smoothing.

Owner: the perception work (``supervisor/perception``, ``supervisor/smoothing``).
"""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field, model_validator

from supervisor.config.base import StrictModel

_SHA256_PATTERN = r"^[0-9a-fA-F]{64}$"


class PoseVariant(StrEnum):
    """Which official Pose Landmarker bundle to use when no local file is given."""

    LITE = "lite"
    FULL = "full"


class OperatorRule(StrEnum):
    """How the operator's hand is chosen when several hands are in view."""

    LARGEST = "largest"  # the hand with the largest landmark bounding box (closest to the camera)


class ModelsConfig(StrictModel):
    """Where the MediaPipe model bundles come from."""

    hand_model_path: str | None = Field(
        default=None,
        description="Local hand_landmarker.task; null: the verified copy in cache_dir "
        "(gesture-supervisor models fetch). Env GESTURE_SUPERVISOR_HAND_MODEL overrides.",
    )
    hand_model_sha256: str | None = Field(
        default=None, pattern=_SHA256_PATTERN,
        description="If set, a local hand model must have this SHA-256.",
    )
    pose_variant: PoseVariant = Field(
        default=PoseVariant.LITE, description="Official pose bundle used from the cache: lite or full."
    )
    pose_model_path: str | None = Field(
        default=None,
        description="Local pose landmarker .task; null: the verified copy in cache_dir. "
        "Env GESTURE_SUPERVISOR_POSE_MODEL overrides.",
    )
    pose_model_sha256: str | None = Field(
        default=None, pattern=_SHA256_PATTERN,
        description="If set, a local pose model must have this SHA-256.",
    )
    cache_dir: str | None = Field(
        default=None,
        description="Download cache for `models fetch`; null: $XDG_CACHE_HOME/gesture-supervisor/models "
        "(~/.cache/...).",
    )


class _LandmarkerThresholds(StrictModel):
    """Score thresholds shared by MediaPipe's hand and pose landmarkers."""

    min_detection_confidence: float = Field(
        default=0.5, ge=0.0, le=1.0, description="Detector (palm / person) score threshold."
    )
    min_presence_confidence: float = Field(
        default=0.5, ge=0.0, le=1.0, description="Presence score threshold."
    )
    min_tracking_confidence: float = Field(
        default=0.5, ge=0.0, le=1.0, description="Tracking score below which the detector reruns."
    )


class HandsConfig(_LandmarkerThresholds):
    """MediaPipe HandLandmarker options."""

    num_hands: int = Field(default=2, ge=1, le=2, description="Most hands detected per frame.")
    second_look: bool = Field(
        default=True,
        description="When the pose shows more wrists than hands were found, look again in a crop "
        "around each such wrist, rotated forearm-up (needs the pose model).",
    )
    zoom_out: bool = Field(
        default=True,
        description="When no look found any hand, look once more at the frame padded by a quarter "
        "of its size on every side: the palm detector misses hands that fill the frame or are cut "
        "by it (a stop hand held up close to the camera).",
    )
    close_up: bool = Field(
        default=True,
        description="When the zoom-out look found no hand either, give the whole frame, then square "
        "windows of it, to the hand landmark model without its palm detector: a hand filling the "
        "frame (held up to the camera) or washed out, that the palm detector misses.",
    )
    far: bool = Field(
        default=True,
        description="When no other look found a hand, give overlapping tiles of the frame (half its "
        "shorter side) to the hand landmarker: a far operator's hand (a 35 px palm at 3 m in 720 p) "
        "is too small for the palm detector in the whole frame.",
    )
    reread: bool = Field(
        default=True,
        description="A hand in a still (detect, evaluate) the classifier reads as no gesture is read "
        "again on its tracking crop and on that crop mirrored; when both re-reads agree on a "
        "gesture, that is the answer (the landmark model misplaces a finger on some crops of a "
        "hand). A stream does not: its next frame reads the hand on the tracking crop.",
    )


class PoseConfig(_LandmarkerThresholds):
    """MediaPipe PoseLandmarker options."""

    enabled: bool = Field(default=True, description="Run the pose landmarker (person distance).")
    num_poses: int = Field(default=4, ge=1, le=10, description="Most people detected per frame.")
    input_width_px: int | None = Field(
        default=640, ge=64, le=16384,
        description="Frames wider than this are shrunk to it (area averaging) before the pose model; "
        "null: full resolution. Measured on 1280x720 video (docs/performance.md): 640 px finds at "
        "least as many people, for less time.",
    )
    concurrent: bool = Field(
        default=True,
        description="Run the pose model on its own thread, at the same time as the hand model "
        "(false: one after the other on one thread).",
    )
    max_wait_s: float = Field(
        default=0.0, ge=0.0, le=1.0,
        description="Concurrent only: how long a frame's evidence waits, after its hands, for the "
        "pose of the same frame. Beyond it the evidence goes out with the newest finished pose (an "
        "earlier frame, whose capture time the person distances carry as their age). 0: never wait, "
        "the two models work on consecutive frames at once (bench --paced 30 on 2 cores: hands on "
        "98.8 % of the camera's frames, against 92.7 % waiting 10 ms; docs/performance.md).",
    )


class DegradeConfig(StrictModel):
    """Perception behind the camera sheds optional work in a stated order (perception/degrade.py)."""

    enabled: bool = Field(
        default=True,
        description="false: never shed work (still judged and reported); a CPU too slow for the "
        "camera then ends in stale_evidence.",
    )
    window_s: float = Field(
        default=1.0, ge=0.2, le=10.0, description="Perception is judged behind or not per window this long."
    )
    behind_drop_fraction: float = Field(
        default=0.1, ge=0.0, le=0.9,
        description="More of the camera's frames than this fraction dropped in a window: behind.",
    )
    behind_latency_s: float | None = Field(
        default=None, gt=0.0, le=2.0,
        description="Capture->evidence p90 in a window above this: behind. At most, and by default "
        "(null), proximity.separation.pipeline_latency_s: the latency the envelope assumes.",
    )
    restore_after_s: float = Field(
        default=3.0, ge=0.5, le=60.0,
        description="This long without a behind window gives one level back (doubled, up to 8x, "
        "after a level given back fell behind again at once).",
    )
    pose_floor_hz: float = Field(
        default=8.0, ge=2.0, le=60.0,
        description="The pose rate is never lowered below this (person distances at least this often).",
    )


class LandmarkFilterConfig(StrictModel):
    """Constant-velocity Kalman filter per landmark (image and world coordinates)."""

    image_accel_std: float = Field(
        default=4.0, gt=0.0, le=1000.0,
        description="Process noise: acceleration std of image landmarks (image widths/s^2).",
    )
    image_measurement_std: float = Field(
        default=0.006, gt=0.0, le=1.0,
        description="Measurement noise std of image landmarks (image widths).",
    )
    world_accel_std: float = Field(
        default=2.0, gt=0.0, le=1000.0, description="Process noise of world landmarks (m/s^2)."
    )
    world_measurement_std: float = Field(
        default=0.004, gt=0.0, le=1.0, description="Measurement noise std of world landmarks (m)."
    )
    gate_mahalanobis: float = Field(
        default=5.0, gt=0.0, le=100.0,
        description="A landmark farther than this many standard deviations from the prediction is "
        "an outlier and skipped.",
    )
    max_outlier_fraction: float = Field(
        default=0.25, ge=0.0, le=1.0,
        description="When more than this share of a hand's landmarks are outliers at once, the hand "
        "moved or changed shape: every filter restarts from the measurement (no added delay).",
    )
    max_consecutive_outliers: int = Field(
        default=2, ge=0, le=30,
        description="After this many outliers in a row the filter re-starts from the measurement "
        "(the hand really moved).",
    )


class EvidenceFilterConfig(StrictModel):
    """Kalman filter over gesture class probabilities: one bad frame neither starts nor stops."""

    process_std: float = Field(
        default=0.6, gt=0.0, le=100.0,
        description="Random-walk std of a class probability per sqrt(second).",
    )
    measurement_std: float = Field(
        default=0.25, gt=0.0, le=10.0, description="Measurement noise std of one frame's probabilities."
    )
    enter_threshold: float = Field(
        default=0.6, ge=0.0, le=1.0, description="A gesture is reported once its probability reaches this."
    )
    exit_threshold: float = Field(
        default=0.4, ge=0.0, le=1.0,
        description="The reported gesture is kept until its probability falls below this.",
    )
    min_consistent_frames: int = Field(
        default=2, ge=1, le=30,
        description="A new gesture must be the classifier's answer in this many frames in a row.",
    )

    @model_validator(mode="after")
    def _hysteresis_ordered(self) -> EvidenceFilterConfig:
        if self.exit_threshold > self.enter_threshold:
            raise ValueError(
                f"exit_threshold ({self.exit_threshold}) must not exceed enter_threshold "
                f"({self.enter_threshold})"
            )
        return self


class TrackingConfig(StrictModel):
    """Identity of hands and people across frames, and the operator choice."""

    max_match_distance: float = Field(
        default=0.2, gt=0.0, le=2.0,
        description="Largest centroid jump (image widths) between frames that keeps a track id.",
    )
    dropout_s: float = Field(
        default=0.3, gt=0.0, le=10.0,
        description="A track unseen this long is dropped; its filters restart when seen again.",
    )
    operator_rule: OperatorRule = Field(
        default=OperatorRule.LARGEST,
        description="How the operator is chosen among several hands (kept while executing).",
    )


class PerceptionConfig(StrictModel):
    """``perception:`` section."""

    source: str = Field(
        default="camera:0",
        description="Frame source: camera:INDEX, video:PATH, images:DIR, stream:URL or gst:PIPELINE.",
    )
    mirror: bool = Field(default=False, description="Flip frames horizontally (selfie-style camera).")
    camera_timeout_s: float = Field(
        default=0.5, gt=0.0, le=30.0,
        description="A live source that delivers no frame for this long raises camera_stall.",
    )
    frame_rate_hz: float = Field(
        default=30.0, ge=1.0, le=240.0,
        description="Frames per second the camera delivers: the safety envelope runs the evidence "
        "filter at this rate to compute how long the e-stop gesture takes (check-config --show).",
    )
    models: ModelsConfig = Field(default_factory=ModelsConfig)
    hands: HandsConfig = Field(default_factory=HandsConfig)
    pose: PoseConfig = Field(default_factory=PoseConfig)
    landmark_filter: LandmarkFilterConfig = Field(default_factory=LandmarkFilterConfig)
    evidence_filter: EvidenceFilterConfig = Field(default_factory=EvidenceFilterConfig)
    tracking: TrackingConfig = Field(default_factory=TrackingConfig)
    degrade: DegradeConfig = Field(default_factory=DegradeConfig)
