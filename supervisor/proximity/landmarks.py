"""One person's pose as the perception edge hands it to the proximity model (pure value).

The perception edge builds a :class:`PoseLandmarks` per detected person from a MediaPipe
``PoseLandmarkerResult`` (``pose_landmarks[i]`` and ``pose_world_landmarks[i]``) with
:meth:`PoseLandmarks.from_task_landmarks`, which only reads the ``x``, ``y``, ``z``,
``visibility`` and ``presence`` attributes: this module does not import MediaPipe.

Coordinates follow MediaPipe's conventions:

* image landmarks: ``x``, ``y`` normalised to ``[0, 1]`` by image width and height (x right,
  y down; values slightly outside ``[0, 1]`` occur for points outside the frame), ``z`` a
  relative depth on roughly the scale of ``x`` with the hips' midpoint at 0;
* world landmarks: metres, origin at the hips' midpoint, axes roughly aligned with the camera
  (x right, y down, z away from the camera).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol

import numpy as np
import numpy.typing as npt

NUM_POSE_LANDMARKS = 33

FloatArray = npt.NDArray[np.float64]


class PoseLandmark(IntEnum):
    """Index of each of the 33 BlazePose landmarks (MediaPipe's order)."""

    NOSE = 0
    LEFT_EYE_INNER = 1
    LEFT_EYE = 2
    LEFT_EYE_OUTER = 3
    RIGHT_EYE_INNER = 4
    RIGHT_EYE = 5
    RIGHT_EYE_OUTER = 6
    LEFT_EAR = 7
    RIGHT_EAR = 8
    MOUTH_LEFT = 9
    MOUTH_RIGHT = 10
    LEFT_SHOULDER = 11
    RIGHT_SHOULDER = 12
    LEFT_ELBOW = 13
    RIGHT_ELBOW = 14
    LEFT_WRIST = 15
    RIGHT_WRIST = 16
    LEFT_PINKY = 17
    RIGHT_PINKY = 18
    LEFT_INDEX = 19
    RIGHT_INDEX = 20
    LEFT_THUMB = 21
    RIGHT_THUMB = 22
    LEFT_HIP = 23
    RIGHT_HIP = 24
    LEFT_KNEE = 25
    RIGHT_KNEE = 26
    LEFT_ANKLE = 27
    RIGHT_ANKLE = 28
    LEFT_HEEL = 29
    RIGHT_HEEL = 30
    LEFT_FOOT_INDEX = 31
    RIGHT_FOOT_INDEX = 32


class _TaskLandmark(Protocol):
    """What MediaPipe's ``NormalizedLandmark`` / ``Landmark`` look like (duck-typed)."""

    @property
    def x(self) -> float | None: ...
    @property
    def y(self) -> float | None: ...
    @property
    def z(self) -> float | None: ...
    @property
    def visibility(self) -> float | None: ...
    @property
    def presence(self) -> float | None: ...


Point3 = tuple[float, float, float]


def _points(values: Iterable[Sequence[float]], what: str) -> tuple[Point3, ...]:
    points = tuple((float(p[0]), float(p[1]), float(p[2])) for p in values)
    if len(points) != NUM_POSE_LANDMARKS:
        raise ValueError(f"{what}: expected {NUM_POSE_LANDMARKS} landmarks, got {len(points)}")
    if not all(math.isfinite(c) for p in points for c in p):
        raise ValueError(f"{what}: landmark coordinates must be finite")
    return points


def _scores(values: Iterable[float], what: str) -> tuple[float, ...]:
    scores = tuple(float(v) for v in values)
    if len(scores) != NUM_POSE_LANDMARKS:
        raise ValueError(f"{what}: expected {NUM_POSE_LANDMARKS} values, got {len(scores)}")
    if not all(0.0 <= s <= 1.0 for s in scores):
        raise ValueError(f"{what}: scores must lie in [0, 1]")
    return scores


def _or_zero(value: float | None) -> float:
    return 0.0 if value is None else float(value)


@dataclass(frozen=True, slots=True)
class PoseLandmarks:
    """The 33 landmarks of one detected person in one frame.

    Attributes:
        image: 33 ``(x, y, z)`` image landmarks, x and y normalised by image width/height.
        visibility: 33 scores in ``[0, 1]``: how likely the point is visible (not occluded).
        presence: 33 scores in ``[0, 1]``: how likely the point is inside the frame.
        world: 33 ``(x, y, z)`` world landmarks in metres (hip-centred), or ``None`` when the
            model gave none.
        image_width: width in pixels of the image the landmarks were measured in.
        image_height: height in pixels of that image.
    """

    image: tuple[Point3, ...]
    visibility: tuple[float, ...]
    presence: tuple[float, ...]
    world: tuple[Point3, ...] | None
    image_width: int
    image_height: int

    def __post_init__(self) -> None:
        # Normalise and validate once, so every consumer can trust the shape.
        object.__setattr__(self, "image", _points(self.image, "image landmarks"))
        object.__setattr__(self, "visibility", _scores(self.visibility, "visibility"))
        object.__setattr__(self, "presence", _scores(self.presence, "presence"))
        if self.world is not None:
            object.__setattr__(self, "world", _points(self.world, "world landmarks"))
        if self.image_width <= 0 or self.image_height <= 0:
            raise ValueError(
                f"image size must be positive, got {self.image_width}x{self.image_height}"
            )

    @classmethod
    def from_arrays(
        cls,
        image: npt.ArrayLike,
        visibility: npt.ArrayLike,
        *,
        presence: npt.ArrayLike | None = None,
        world: npt.ArrayLike | None = None,
        image_width: int,
        image_height: int,
    ) -> PoseLandmarks:
        """Build from arrays: ``image`` and ``world`` of shape (33, 3), scores of shape (33,).

        ``presence=None`` copies ``visibility``; scores are clipped to [0, 1].

        Raises:
            ValueError: a shape is wrong, a coordinate is not finite or a score is outside [0, 1].
        """
        img = np.asarray(image, dtype=np.float64).reshape(-1, 3)
        vis = np.clip(np.asarray(visibility, dtype=np.float64).reshape(-1), 0.0, 1.0)
        pres = vis if presence is None else np.asarray(presence, dtype=np.float64).reshape(-1)
        wld = None if world is None else np.asarray(world, dtype=np.float64).reshape(-1, 3)
        return cls(
            image=_points(img.tolist(), "image landmarks"),
            visibility=tuple(vis.tolist()),
            presence=tuple(np.clip(pres, 0.0, 1.0).tolist()),
            world=None if wld is None else _points(wld.tolist(), "world landmarks"),
            image_width=int(image_width),
            image_height=int(image_height),
        )

    @classmethod
    def from_task_landmarks(
        cls,
        image_landmarks: Sequence[_TaskLandmark],
        world_landmarks: Sequence[_TaskLandmark] | None,
        image_width: int,
        image_height: int,
    ) -> PoseLandmarks:
        """Build from one person of a MediaPipe ``PoseLandmarkerResult``.

        Args:
            image_landmarks: ``result.pose_landmarks[i]`` (normalised landmarks).
            world_landmarks: ``result.pose_world_landmarks[i]``, or ``None``.
            image_width: width in pixels of the image given to the landmarker.
            image_height: its height in pixels.

        Raises:
            ValueError: not 33 landmarks, or non-finite coordinates.
        """

        def xyz(lm: _TaskLandmark) -> Point3:
            return (_or_zero(lm.x), _or_zero(lm.y), _or_zero(lm.z))

        return cls(
            image=tuple(xyz(lm) for lm in image_landmarks),
            visibility=tuple(min(1.0, max(0.0, _or_zero(lm.visibility))) for lm in image_landmarks),
            presence=tuple(min(1.0, max(0.0, _or_zero(lm.presence))) for lm in image_landmarks),
            world=None if world_landmarks is None else tuple(xyz(lm) for lm in world_landmarks),
            image_width=int(image_width),
            image_height=int(image_height),
        )

    def pixels(self) -> FloatArray:
        """Image landmarks in pixels, shape (33, 2)."""
        img = np.asarray(self.image, dtype=np.float64)[:, :2]
        return img * np.array([self.image_width, self.image_height], dtype=np.float64)

    def world_array(self) -> FloatArray | None:
        """World landmarks in metres, shape (33, 3), or ``None``."""
        return None if self.world is None else np.asarray(self.world, dtype=np.float64)

    def score(self, index: int) -> float:
        """How much a landmark can be trusted: the lower of its visibility and presence."""
        return min(self.visibility[index], self.presence[index])

    def bbox_px(self, min_score: float = 0.5) -> tuple[float, float, float, float]:
        """``(x, y, w, h)`` in pixels around the landmarks scoring at least ``min_score``
        (all landmarks when none does)."""
        px = self.pixels()
        keep = [i for i in range(NUM_POSE_LANDMARKS) if self.score(i) >= min_score]
        pts = px[keep] if keep else px
        x0, y0 = pts.min(axis=0)
        x1, y1 = pts.max(axis=0)
        return (float(x0), float(y0), float(x1 - x0), float(y1 - y0))
