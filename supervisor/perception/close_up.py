"""A close-up look: the hand landmark model on the whole frame, without the palm detector.

A hand held up close to the camera fills the frame. MediaPipe's palm detector misses many such
hands even in the padded frame of the zoom-out look (a grey 128 px close-up source: no look
found 17 of its 18 hands). Its landmark model finds them: it was trained on crops in which a
hand fills most of the square, which is what such a frame already is. MediaPipe's own
HandLandmarker runs that model only on crops its palm detector (or the previous frame) gives
it, so this look runs the same model from the same ``.task`` bundle directly, through LiteRT
(Google's TFLite runtime):

1. the frame, letterboxed into a square, is the crop;
2. the crop MediaPipe's tracking would derive from those landmarks (the hand turned
   wrist-to-fingers up, twice its size, as its ``HandLandmarksToRectCalculator`` and
   ``RectTransformationCalculator`` do) is looked at once more, which puts the hand where the
   model expects it;
3. the hand is kept when the model's hand-presence score passes ``min_presence_confidence``
   on both crops and most of its landmarks lie in the frame.

It runs only when every earlier look found no hand at all, and its landmarks are mapped back
into the frame, so everything downstream sees an ordinary hand, classified like any other.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from supervisor.config.perception import HandsConfig
from supervisor.errors import ModelError, ModelLoadError
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.perception.frames import Frame
from supervisor.perception.native_log import quiet_native_stderr
from supervisor.perception.second_look import Image, mapped_to_frame, square_crop, warp_square

#: The landmark model inside MediaPipe's hand landmarker bundle.
LANDMARK_MODEL_IN_BUNDLE = "hand_landmarks_detector.tflite"
INPUT_PX = 224  # the landmark model's square input

# Landmarks MediaPipe's HandLandmarksToRectCalculator derives the next crop from.
_RECT_LANDMARKS = (0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18)
_RECT_SCALE = 2.0  # RectTransformationCalculator in MediaPipe's hand tracking: scale 2, shift -0.1
_RECT_SHIFT_UP = 0.1


@dataclass(frozen=True, slots=True)
class ModelOutput:
    """One run of the landmark model on a square crop."""

    hand: HandLandmarks  # in the crop's pixels (INPUT_PX square)
    presence: float  # the model's hand-presence score, 0..1


def hand_rect(hand: HandLandmarks) -> tuple[npt.NDArray[np.float64], float, float]:
    """The next crop of ``hand`` as MediaPipe's tracking derives it: centre, side, rotation.

    The rotation (degrees, CCW) turns the hand's wrist-to-fingers axis to point up; the side
    is twice the longer side of the landmarks' box in that turned frame, the centre moved a
    tenth of it towards the fingers.
    """
    px = hand.image_px
    wrist = px[Landmark.WRIST]
    knuckles = (px[Landmark.INDEX_MCP] + px[Landmark.RING_MCP]) / 2.0
    towards = (knuckles + px[Landmark.MIDDLE_MCP]) / 2.0 - wrist
    rotation = 90.0 - math.degrees(math.atan2(-towards[1], towards[0]))
    theta = math.radians(rotation)
    # ``turn`` takes the upright crop's axes to the frame's (as square_crop's linear part), so
    # its transpose takes frame points into the upright frame: rows p -> p @ turn.
    turn = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    upright = px[list(_RECT_LANDMARKS)] @ turn
    low, high = upright.min(axis=0), upright.max(axis=0)
    centre_upright = (low + high) / 2.0
    size = high - low
    centre_upright[1] -= _RECT_SHIFT_UP * size[1]  # up, towards the fingers
    centre = centre_upright @ turn.T  # back into the frame
    return centre, _RECT_SCALE * float(size.max()), rotation


class LandmarkModel:
    """The bundle's hand landmark model, run through LiteRT on one square crop at a time."""

    def __init__(self, hand_model: Path) -> None:
        """Load the model out of the ``.task`` bundle (setup-path).

        Raises:
            ModelLoadError: the bundle has no landmark model or LiteRT cannot load it.
        """
        from ai_edge_litert.interpreter import Interpreter  # noqa: PLC0415 (slow import, only if used)

        try:
            with zipfile.ZipFile(hand_model) as bundle:
                blob = bundle.read(LANDMARK_MODEL_IN_BUNDLE)
            with quiet_native_stderr():  # LiteRT announces its CPU delegate on stderr
                self._interpreter: Any = Interpreter(model_content=blob, num_threads=1)
                self._interpreter.allocate_tensors()
                self._interpreter.invoke()  # warm-up: the first run's messages go here too
        except (OSError, KeyError, ValueError, RuntimeError, zipfile.BadZipFile) as exc:
            raise ModelLoadError(
                f"hand model {hand_model}: its {LANDMARK_MODEL_IN_BUNDLE} cannot be loaded ({exc}); "
                "is it a hand landmarker .task bundle?"
            ) from exc
        self._input = self._interpreter.get_input_details()[0]["index"]
        outputs = {d["name"]: d["index"] for d in self._interpreter.get_output_details()}
        # MediaPipe's hand landmark model: image landmarks (crop px), presence, handedness
        # (the score of "Right", MediaPipe's mirrored naming), world landmarks (metres).
        self._landmarks, self._presence = outputs["Identity"], outputs["Identity_1"]
        self._right, self._world = outputs["Identity_2"], outputs["Identity_3"]

    def run(self, crop_rgb: Image) -> ModelOutput:
        """Landmarks in one ``INPUT_PX`` square RGB crop (tick-path).

        Raises:
            ModelError: LiteRT failed, or the model returned something that is not a hand.
        """
        tensor = crop_rgb.astype(np.float32)[None] / 255.0
        try:
            self._interpreter.set_tensor(self._input, tensor)
            self._interpreter.invoke()
            image = self._interpreter.get_tensor(self._landmarks).reshape(21, 3) / INPUT_PX
            presence = float(self._interpreter.get_tensor(self._presence).ravel()[0])
            right = float(self._interpreter.get_tensor(self._right).ravel()[0])
            world = self._interpreter.get_tensor(self._world).reshape(21, 3)
            hand = HandLandmarks(
                image=image.astype(np.float64),
                world=world.astype(np.float64),
                handedness="Right" if right >= 0.5 else "Left",
                handedness_score=min(1.0, max(0.0, right, 1.0 - right)),
                image_width=INPUT_PX,
                image_height=INPUT_PX,
            )
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"hand landmark model (close-up look) failed: {exc}") from exc
        return ModelOutput(hand, min(1.0, max(0.0, presence)))


@dataclass(frozen=True, slots=True)
class CloseUpParams:
    """When a close-up look's hand is kept."""

    min_presence: float = 0.5  # MediaPipe's default min_hand_presence_confidence
    min_inside_fraction: float = 0.5  # of its landmarks that must lie in the frame


def close_up_look(
    image_bgr: Image, model: LandmarkModel, params: CloseUpParams = CloseUpParams()
) -> tuple[HandLandmarks, ...]:
    """The hand the landmark model sees in the whole frame, in the frame's coordinates (or none).

    Raises:
        ModelError: the model failed.
    """
    height, width = image_bgr.shape[:2]
    rgb = np.ascontiguousarray(image_bgr[:, :, ::-1])
    whole = square_crop(np.array([width / 2.0, height / 2.0]), float(max(width, height)), 0.0, INPUT_PX)
    first = model.run(warp_square(rgb, whole, INPUT_PX))
    if first.presence < params.min_presence:
        return ()
    seen = mapped_to_frame(first.hand, whole, width, height)
    centre, side, rotation = hand_rect(seen)
    refined = square_crop(centre, side, rotation, INPUT_PX)
    second = model.run(warp_square(rgb, refined, INPUT_PX))
    if second.presence < params.min_presence:
        return ()
    hand = mapped_to_frame(second.hand, refined, width, height)
    if hand.inside_fraction() < params.min_inside_fraction:
        return ()
    return (hand,)


class CloseUp:
    """The close-up look as a pipeline stage (its own copy of the landmark model).

    In a stream with no hand in view it would run on every frame; after a look that found
    nothing, the next one waits ``backoff_s`` of capture time (0 for stills).
    """

    def __init__(
        self, hand_model: Path, hands: HandsConfig, *, backoff_s: float = 0.0
    ) -> None:
        """Load the model (setup-path).

        Raises:
            ModelLoadError: the landmark model cannot be loaded from ``hand_model``.
        """
        self._model = LandmarkModel(hand_model)
        self._params = CloseUpParams(min_presence=hands.min_presence_confidence)
        self.looks_run = 0  # frames looked at (diagnostics, tests)
        self._backoff_s = backoff_s
        self._quiet_until = -math.inf

    def due(self, frame: Frame, hands: tuple[HandLandmarks, ...]) -> bool:
        """Whether this frame gets a close-up look: no hand found yet, and not backing off."""
        return not hands and frame.t_capture >= self._quiet_until

    def find(self, frame: Frame) -> tuple[HandLandmarks, ...]:
        """The hand filling ``frame``, if there is one (tick-path; call only when :meth:`due`).

        Raises:
            ModelError: the model failed.
        """
        self.looks_run += 1
        found = close_up_look(frame.image_bgr, self._model, self._params)
        if not found:
            self._quiet_until = frame.t_capture + self._backoff_s
        return found
