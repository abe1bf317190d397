"""Pinhole camera geometry for the distance model (pure).

Camera frame: x right, y down, z along the optical axis (forward). A level frame is the camera
frame turned up by ``pitch`` about x, so that its y axis points straight down to the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from supervisor.config.proximity import CameraConfig


@dataclass(frozen=True, slots=True)
class CameraGeometry:
    """Intrinsics at a reference resolution, plus the optional mounting.

    Attributes:
        focal_px: focal length in pixels at ``width_px`` (square pixels).
        width_px: reference image width.
        height_px: reference image height.
        mounting_height_m: camera height above the floor, or ``None`` when unknown.
        pitch_rad: downward tilt of the optical axis (positive looks down).
    """

    focal_px: float
    width_px: int
    height_px: int
    mounting_height_m: float | None = None
    pitch_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (self.focal_px > 0.0 and self.width_px > 0 and self.height_px > 0):
            raise ValueError(
                f"camera: focal length and image size must be positive, got f={self.focal_px} "
                f"size={self.width_px}x{self.height_px}"
            )

    @classmethod
    def from_config(cls, cfg: CameraConfig) -> CameraGeometry:
        """The camera described by ``proximity.camera``."""
        if cfg.focal_length_px is not None:
            focal = cfg.focal_length_px
        else:
            assert cfg.horizontal_fov_deg is not None  # the config validator guarantees one
            focal = focal_from_fov(cfg.horizontal_fov_deg, cfg.image_width_px)
        return cls(
            focal_px=focal,
            width_px=cfg.image_width_px,
            height_px=cfg.image_height_px,
            mounting_height_m=cfg.mounting_height_m,
            pitch_rad=math.radians(cfg.pitch_deg),
        )

    def focal_for(self, width_px: int) -> float:
        """Focal length in pixels for an image of ``width_px`` (same sensor, resized)."""
        return self.focal_px * width_px / self.width_px

    def ray(self, u_px: float, v_px: float, width_px: int, height_px: int) -> tuple[float, float]:
        """Normalised image coordinates ``((u - cx) / f, (v - cy) / f)`` of a pixel."""
        f = self.focal_for(width_px)
        return ((u_px - width_px / 2.0) / f, (v_px - height_px / 2.0) / f)


def focal_from_fov(horizontal_fov_deg: float, width_px: int) -> float:
    """Pinhole focal length in pixels from the horizontal field of view.

    Raises:
        ValueError: the field of view is not strictly between 0 and 180 degrees.
    """
    if not 0.0 < horizontal_fov_deg < 180.0:
        raise ValueError(f"horizontal field of view must be in (0, 180) degrees, got {horizontal_fov_deg}")
    return (width_px / 2.0) / math.tan(math.radians(horizontal_fov_deg) / 2.0)
