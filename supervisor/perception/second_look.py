"""A second look for hands the hand detector missed, guided by the pose (as MediaPipe Holistic).

The palm detector misses hands that are small, blurred, turned sideways or upside down; the pose
model often still has the arm. When the hand model found fewer hands than the pose shows wrists
in view, each wrist that has no detected hand near it gets a second look:

1. a square crop centred a little beyond the wrist along the forearm (elbow → wrist), its side
   ``crop_forearms`` forearm lengths (the hand is about 0.7 forearms long and may bend at the
   wrist either way), never smaller than ``min_crop_px``;
2. rotated so that the forearm points up in the crop: the palm detector finds upright hands best;
3. the hand landmarker (IMAGE mode, one hand) runs on the crop;
4. its landmarks are mapped back into the frame (image landmarks through the inverse of the crop
   transform, world landmarks rotated back), so everything downstream sees an ordinary hand.

A hand found this way is kept only when its wrist lies within ``max_wrist_offset_forearms``
forearm lengths of the pose wrist (it is that arm's hand) and it does not overlap a hand already
found. Nothing runs when every wrist in view already has a hand: the cost is paid only on frames
that need it (measured in docs/recognition.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from supervisor.config.perception import HandsConfig
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.perception.backoff import Backoff
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode
from supervisor.proximity.landmarks import PoseLandmark, PoseLandmarks

Image = npt.NDArray[np.uint8]
#: Runs the hand landmarker on one (crop) image and returns the hands found in it.
CropDetector = Callable[[Image], Sequence[HandLandmarks]]

#: (wrist, elbow) of each arm.
ARMS: tuple[tuple[PoseLandmark, PoseLandmark], ...] = (
    (PoseLandmark.LEFT_WRIST, PoseLandmark.LEFT_ELBOW),
    (PoseLandmark.RIGHT_WRIST, PoseLandmark.RIGHT_ELBOW),
)


@dataclass(frozen=True, slots=True)
class SecondLookParams:
    """How wrists are chosen and cropped (defaults from the geometry of a human arm)."""

    min_wrist_visibility: float = 0.5  # pose visibility of wrist and elbow
    crop_forearms: float = 1.6  # crop side, in forearm lengths
    centre_forearms: float = 0.35  # crop centre beyond the wrist, along the forearm
    min_crop_px: float = 64.0
    crop_size_px: int = 256  # the crop is resampled to this square
    covered_forearms: float = 0.6  # a detected hand's wrist this close: the wrist has its hand
    max_wrist_offset_forearms: float = 0.6  # a found hand's wrist must be this close to the pose's


@dataclass(frozen=True, slots=True)
class WristCrop:
    """One wrist to look at again: where, how large, and the transform crop → frame."""

    wrist_px: tuple[float, float]
    forearm_px: float
    to_frame: npt.NDArray[np.float64]  # 2x3 affine: crop pixels -> frame pixels
    rotation_deg: float  # crop rotated CCW by this against the frame


def _px(pose: PoseLandmarks, index: PoseLandmark) -> npt.NDArray[np.float64]:
    x, y, _ = pose.image[index]
    return np.array([x * pose.image_width, y * pose.image_height], dtype=np.float64)


def wrists_in_view(poses: Sequence[PoseLandmarks], params: SecondLookParams) -> list[tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """(wrist, elbow) pixel positions of every arm whose wrist and elbow are visible in the frame."""
    arms = []
    for pose in poses:
        for wrist, elbow in ARMS:
            if min(pose.visibility[wrist], pose.visibility[elbow]) < params.min_wrist_visibility:
                continue
            w = _px(pose, wrist)
            if not (0 <= w[0] < pose.image_width and 0 <= w[1] < pose.image_height):
                continue
            arms.append((w, _px(pose, elbow)))
    return arms


def crops_needed(
    hands: Sequence[HandLandmarks], poses: Sequence[PoseLandmarks], params: SecondLookParams
) -> list[WristCrop]:
    """The wrists to look at again: none unless fewer hands were found than wrists are in view."""
    arms = wrists_in_view(poses, params)
    if len(hands) >= len(arms):
        return []
    hand_wrists = [h.image_px[Landmark.WRIST] for h in hands]
    crops = []
    for wrist, elbow in arms:
        forearm = elbow - wrist
        length = float(np.linalg.norm(forearm))
        if length < 1.0:
            continue
        if any(float(np.linalg.norm(w - wrist)) < params.covered_forearms * length for w in hand_wrists):
            continue
        crops.append(wrist_crop(wrist, elbow, params))
    return crops


def wrist_crop(
    wrist: npt.NDArray[np.float64], elbow: npt.NDArray[np.float64], params: SecondLookParams
) -> WristCrop:
    """The square crop around ``wrist``, rotated so that the forearm (elbow → wrist) points up."""
    along = wrist - elbow
    length = float(np.linalg.norm(along))
    unit = along / length
    centre = wrist + unit * params.centre_forearms * length
    side = max(params.crop_forearms * length, params.min_crop_px)
    # Angle of the forearm in the image (CCW from image right, y down); turn it to 90° (up).
    forearm_deg = math.degrees(math.atan2(-unit[1], unit[0]))
    rotation = 90.0 - forearm_deg
    to_frame = square_crop(centre, side, rotation, params.crop_size_px)
    return WristCrop((float(wrist[0]), float(wrist[1])), length, to_frame, rotation)


def square_crop(
    centre: npt.NDArray[np.float64], side: float, rotation_deg: float, size: int
) -> npt.NDArray[np.float64]:
    """The 2x3 affine taking a ``size`` px square crop to the frame's pixels.

    The crop covers ``side`` frame pixels around ``centre``, turned CCW by ``rotation_deg``
    against the frame (what points ``90 - rotation_deg`` degrees in the frame points up in it).
    """
    scale = side / size
    theta = math.radians(rotation_deg)
    cos, sin = math.cos(theta), math.sin(theta)
    # Crop pixels (y down) to frame pixels: a rotation that takes the crop's "up" (0, -1) to the
    # wanted direction, scaled, centred on ``centre``.
    linear = scale * np.array([[cos, -sin], [sin, cos]], dtype=np.float64)
    offset = centre - linear @ np.array([size / 2.0, size / 2.0])
    return np.hstack([linear, offset[:, None]])


def warp_square(image: Image, to_frame: npt.NDArray[np.float64], size: int) -> Image:
    """The pixels of the ``size`` px square crop ``to_frame`` describes (black outside the frame)."""
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    out = cv2.warpAffine(image, to_frame, (size, size), flags=flags,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    return np.asarray(out, dtype=np.uint8)


def cut(image: Image, crop: WristCrop, params: SecondLookParams) -> Image:
    """The crop's pixels (black outside the frame)."""
    return warp_square(image, crop.to_frame, params.crop_size_px)


def to_frame(hand: HandLandmarks, crop: WristCrop, width: int, height: int) -> HandLandmarks:
    """A hand found in the crop, expressed in the frame's coordinates."""
    return mapped_to_frame(hand, crop.to_frame, width, height)


def mapped_to_frame(
    hand: HandLandmarks, affine: npt.NDArray[np.float64], width: int, height: int
) -> HandLandmarks:
    """``hand``, found in an image derived from the frame, in the frame's ``width`` x ``height``.

    ``affine`` (2x3, similarity) takes that image's pixels to the frame's: image landmarks go
    through it, ``z`` scales like ``x``, world landmarks turn with its rotation.
    """
    crop_px = hand.image_px
    linear = affine[:, :2]
    frame_px = crop_px @ linear.T + affine[:, 2]
    scale = float(np.sqrt(abs(np.linalg.det(linear))))
    image = np.empty((21, 3), dtype=np.float64)
    image[:, 0] = frame_px[:, 0] / width
    image[:, 1] = frame_px[:, 1] / height
    image[:, 2] = hand.image[:, 2] * hand.image_width * scale / width  # z scales like x
    world = hand.world.copy()
    rot = linear / scale
    world[:, :2] = hand.world[:, :2] @ rot.T
    return HandLandmarks(image, world, hand.handedness, hand.handedness_score, width, height)


def _overlaps(a: HandLandmarks, b: HandLandmarks) -> bool:
    ax, ay, aw, ah = a.bbox_px()
    bx, by, bw, bh = b.bbox_px()
    ix = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    iy = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    smaller = max(1.0, min(aw * ah, bw * bh))
    return ix * iy > 0.5 * smaller


def second_look(
    image: Image,
    hands: Sequence[HandLandmarks],
    poses: Sequence[PoseLandmarks],
    detect: CropDetector,
    params: SecondLookParams = SecondLookParams(),
) -> tuple[HandLandmarks, ...]:
    """Hands found by looking again around the wrists that have none (may be empty).

    ``detect`` raises what the landmarker raises (a ``ModelError``); it is called once per crop.
    """
    height, width = image.shape[:2]
    found: list[HandLandmarks] = []
    for crop in crops_needed(hands, poses, params):
        for candidate in detect(cut(image, crop, params)):
            hand = to_frame(candidate, crop, width, height)
            offset = float(np.linalg.norm(hand.image_px[Landmark.WRIST] - np.array(crop.wrist_px)))
            if offset > params.max_wrist_offset_forearms * crop.forearm_px:
                continue
            if any(_overlaps(hand, other) for other in (*hands, *found)):
                continue
            found.append(hand)
            break
    return tuple(found)


#: Crops per frame a stream tracks from frame to frame (one person's two arms); more use stills.
TRACKED_CROPS = 2


class SecondLook:
    """The second look as a pipeline stage: its own hand landmarkers, one hand per crop.

    For stills (``RunMode.IMAGE``) each crop is looked at on its own: palm detector, then landmarks.
    In a stream (``RunMode.VIDEO``) the first :data:`TRACKED_CROPS` crops of each frame each go to
    their own VIDEO-mode landmarker, which, like the main hand landmarker, tracks the hand it found
    in the previous frame's crop instead of running the palm detector again: every crop is cut
    forearm-up around its wrist, so a hand sits in the same place in the crop frame after frame
    (even when the crop's order changes, the crops look alike). It costs about half a still look
    (docs/performance.md). A hand so tracked passes the same checks (near its wrist, no
    overlap) as one detected afresh, and a tracked hand that fades (presence below
    ``min_tracking_confidence``) sends that landmarker back to its palm detector.

    In a stream, a wrist whose hand stays out of sight (an arm hanging at the side, a hand in a
    pocket) would pay for a crop on every frame; after a look that found nothing, the next one
    waits ``backoff_s`` of capture time (0 for stills, where every image stands alone).
    """

    def __init__(
        self,
        hand_model: Path,
        hands: HandsConfig,
        params: SecondLookParams = SecondLookParams(),
        *,
        backoff_s: float = 0.0,
        mode: RunMode = RunMode.IMAGE,
    ) -> None:
        """Load the crop landmarkers (setup-path).

        Raises:
            ModelLoadError: MediaPipe cannot load ``hand_model``.
        """
        self._params = params
        one_hand = hands.model_copy(update={"num_hands": 1})
        self._edges: list[HandLandmarkerEdge] = []
        try:
            self._edges.append(HandLandmarkerEdge(hand_model, one_hand, RunMode.IMAGE))
            if mode is RunMode.VIDEO:
                for _ in range(TRACKED_CROPS):
                    self._edges.append(HandLandmarkerEdge(hand_model, one_hand, RunMode.VIDEO))
        except BaseException:
            self.close()
            raise
        self.crops_run = 0  # crops the landmarker has looked at (diagnostics, tests)
        self._backoff = Backoff(backoff_s)

    def find(
        self, frame: Frame, hands: Sequence[HandLandmarks], poses: Sequence[PoseLandmarks]
    ) -> tuple[HandLandmarks, ...]:
        """Hands the first look missed (tick-path; nothing runs unless a wrist lacks a hand).

        Raises:
            ModelError: the landmarker failed on a crop.
        """
        if not self._backoff.ready(frame.t_capture):
            return ()
        looked = 0

        def detect(crop: Image) -> Sequence[HandLandmarks]:
            nonlocal looked
            # crop k of this frame: its tracking landmarker (streams), else the still one
            edge = self._edges[1 + looked] if 1 + looked < len(self._edges) else self._edges[0]
            looked += 1
            self.crops_run += 1
            return edge.detect(Frame(crop, frame.t_capture, self.crops_run))

        found = second_look(frame.image_bgr, hands, poses, detect, self._params)
        if looked and not found:
            self._backoff.found_nothing(frame.t_capture)
        return found

    def close(self) -> None:
        for edge in self._edges:
            edge.close()
