"""The classifier's input: one hand as MediaPipe's HandLandmarker reports it, as a pure value.

The perception edge builds a :class:`HandLandmarks` from a ``HandLandmarkerResult`` (one per
detected hand); the classifier and the tests only ever see this value, never MediaPipe objects.

Landmark order is MediaPipe's 21-point hand model::

    0 wrist
    1-4   thumb  (CMC, MCP, IP, tip)
    5-8   index  (MCP, PIP, DIP, tip)
    9-12  middle (MCP, PIP, DIP, tip)
    13-16 ring   (MCP, PIP, DIP, tip)
    17-20 pinky  (MCP, PIP, DIP, tip)
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

NUM_LANDMARKS = 21

FloatArray = npt.NDArray[np.float64]


class Landmark(IntEnum):
    """Indices of the 21 MediaPipe hand landmarks."""

    WRIST = 0
    THUMB_CMC = 1
    THUMB_MCP = 2
    THUMB_IP = 3
    THUMB_TIP = 4
    INDEX_MCP = 5
    INDEX_PIP = 6
    INDEX_DIP = 7
    INDEX_TIP = 8
    MIDDLE_MCP = 9
    MIDDLE_PIP = 10
    MIDDLE_DIP = 11
    MIDDLE_TIP = 12
    RING_MCP = 13
    RING_PIP = 14
    RING_DIP = 15
    RING_TIP = 16
    PINKY_MCP = 17
    PINKY_PIP = 18
    PINKY_DIP = 19
    PINKY_TIP = 20


@dataclass(frozen=True, slots=True, eq=False)
class HandLandmarks:
    """One detected hand.

    Attributes:
        image: (21, 3) MediaPipe ``hand_landmarks``: x and y normalised to the image width and
            height (0..1, x right, y down), z relative depth (wrist-origin, about the scale of x).
        world: (21, 3) MediaPipe ``hand_world_landmarks``: metres, origin near the hand's centre,
            axes aligned with the image (x right, y down). Rotation-invariant features use these.
        handedness: ``"Left"`` or ``"Right"`` as MediaPipe names it (it assumes a mirrored image).
        handedness_score: MediaPipe's score for ``handedness`` (0..1).
        image_width: width in pixels of the image the landmarks were found in.
        image_height: height in pixels of that image.

    Raises:
        ValueError: on construction, when an array is not (21, 3), holds a non-finite value, the
            handedness is not Left/Right, the score is outside 0..1, or a size is not positive.
    """

    image: FloatArray
    world: FloatArray
    handedness: str
    handedness_score: float
    image_width: int
    image_height: int

    def __post_init__(self) -> None:
        for name in ("image", "world"):
            array = np.array(getattr(self, name), dtype=np.float64)
            if array.shape != (NUM_LANDMARKS, 3):
                raise ValueError(f"HandLandmarks.{name}: expected shape (21, 3), got {array.shape}")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"HandLandmarks.{name}: contains a non-finite value")
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if self.handedness not in ("Left", "Right"):
            raise ValueError(
                f"HandLandmarks.handedness: expected 'Left' or 'Right', got {self.handedness!r}"
            )
        if not 0.0 <= self.handedness_score <= 1.0:
            raise ValueError(
                f"HandLandmarks.handedness_score: expected 0..1, got {self.handedness_score}"
            )
        if self.image_width <= 0 or self.image_height <= 0:
            raise ValueError(
                "HandLandmarks.image_width/image_height: expected positive sizes, got "
                f"{self.image_width}x{self.image_height}"
            )

    @property
    def image_px(self) -> FloatArray:
        """(21, 2) image landmarks in pixels (x right, y down): aspect-ratio-correct geometry."""
        scale = np.array([self.image_width, self.image_height], dtype=np.float64)
        result: FloatArray = self.image[:, :2] * scale
        return result

    @property
    def image_px3(self) -> FloatArray:
        """(21, 3) image landmarks in pixels, z scaled by the width as MediaPipe scales it like x."""
        scale = np.array([self.image_width, self.image_height, self.image_width], dtype=np.float64)
        result: FloatArray = self.image * scale
        return result

    def bbox_px(self) -> tuple[float, float, float, float]:
        """Bounding box ``(x, y, w, h)`` of the image landmarks in pixels."""
        px = self.image_px
        x0, y0 = px.min(axis=0)
        x1, y1 = px.max(axis=0)
        return float(x0), float(y0), float(x1 - x0), float(y1 - y0)

    def inside_fraction(self) -> float:
        """Fraction of the landmarks inside the image (a hand found in a padded or larger crop)."""
        x, y = self.image_px[:, 0], self.image_px[:, 1]
        inside = (x >= 0) & (x < self.image_width) & (y >= 0) & (y < self.image_height)
        return float(inside.mean())

    def area_px(self) -> float:
        """Area in pixels of the landmark bounding box (the operator rule picks the largest)."""
        _, _, w, h = self.bbox_px()
        return w * h
