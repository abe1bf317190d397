"""A close-up look: the hand landmark model on the whole frame, without the palm detector.

A hand held up close to the camera fills the frame. MediaPipe's palm detector misses many such
hands even in the padded frame of the zoom-out look (a grey 128 px close-up source: no look
found 17 of its 18 hands). Its landmark model finds them: it was trained on crops in which a
hand fills most of the square, which is what such a frame already is. MediaPipe's own
HandLandmarker runs that model only on crops its palm detector (or the previous frame) gives
it, so this look runs the same model from the same ``.task`` bundle directly, through LiteRT
(Google's TFLite runtime):

1. the frame, letterboxed into a square, is the first window; then square windows of the frame
   (``scan_sides`` of its shorter side, overlapping by ``scan_overlap``): the palm detector also
   misses hands that do not fill the frame (washed out by a bright window behind them), and the
   landmark model's presence score finds those in a window around them;
2. in the first window where the model sees a hand, the crop MediaPipe's tracking would derive
   from those landmarks (the hand turned wrist-to-fingers up, twice its size, as its
   ``HandLandmarksToRectCalculator`` and ``RectTransformationCalculator`` do) is looked at once
   more, which puts the hand where the model expects it;
3. the hand is kept when the model's hand-presence score passes ``min_presence_confidence``
   on both crops and most of its landmarks lie in the frame.

It runs only when every earlier look found no hand at all, and its landmarks are mapped back
into the frame, so everything downstream sees an ordinary hand, classified like any other. A
still gets every window; in a stream each look scans only a few windows (the next ones each
time), and a hand once found is tracked: the next look starts with the crop its landmarks give.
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
from supervisor.perception.backoff import Backoff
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


#: A square crop of the frame: the 2x3 affine from the model's input pixels to the frame's.
Window = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CloseUpParams:
    """Where the close-up look looks and when its hand is kept (the scan chosen in docs/recognition.md)."""

    min_presence: float = 0.5  # MediaPipe's default min_hand_presence_confidence
    min_inside_fraction: float = 0.5  # of its landmarks that must lie in the frame
    scan_sides: tuple[float, ...] = (0.7, 0.5, 0.35)  # scan windows' sides, in the frame's shorter side
    scan_overlap: float = 1.0 / 3.0  # of a window's side, between neighbours


def whole_frame(width: int, height: int) -> Window:
    """The frame letterboxed into one square window."""
    return square_crop(np.array([width / 2.0, height / 2.0]), float(max(width, height)), 0.0, INPUT_PX)


def _centres(extent: float, side: float, step: float) -> npt.NDArray[np.float64]:
    if extent <= side:
        return np.array([extent / 2.0])
    return np.linspace(side / 2.0, extent - side / 2.0, math.ceil((extent - side) / step) + 1)


def scan_windows(width: int, height: int, params: CloseUpParams) -> list[Window]:
    """The scan's square windows over the frame, in the order of ``scan_sides``, row by row."""
    windows = []
    for fraction in params.scan_sides:
        side = fraction * min(width, height)
        step = side * (1.0 - params.scan_overlap)
        for y in _centres(height, side, step):
            for x in _centres(width, side, step):
                windows.append(square_crop(np.array([x, y]), side, 0.0, INPUT_PX))
    return windows


def find_in_windows(
    image_bgr: Image, model: LandmarkModel, windows: list[Window], params: CloseUpParams
) -> tuple[tuple[HandLandmarks, ...], Window | None]:
    """The hand in the first of ``windows`` the model sees one in, in the frame's coordinates,
    and the window to track it in next; ``((), None)`` when no window has a hand.

    Raises:
        ModelError: the model failed.
    """
    height, width = image_bgr.shape[:2]
    rgb = np.ascontiguousarray(image_bgr[:, :, ::-1])
    for window in windows:
        first = model.run(warp_square(rgb, window, INPUT_PX))
        if first.presence < params.min_presence:
            continue
        refined = square_crop(*hand_rect(mapped_to_frame(first.hand, window, width, height)), INPUT_PX)
        second = model.run(warp_square(rgb, refined, INPUT_PX))
        if second.presence < params.min_presence:
            continue
        hand = mapped_to_frame(second.hand, refined, width, height)
        if hand.inside_fraction() < params.min_inside_fraction:
            continue
        return (hand,), square_crop(*hand_rect(hand), INPUT_PX)
    return (), None


def close_up_look(
    image_bgr: Image, model: LandmarkModel, params: CloseUpParams = CloseUpParams()
) -> tuple[HandLandmarks, ...]:
    """The hand the landmark model sees in a still: the whole frame first, then every scan window.

    Raises:
        ModelError: the model failed.
    """
    height, width = image_bgr.shape[:2]
    windows = [whole_frame(width, height), *scan_windows(width, height, params)]
    return find_in_windows(image_bgr, model, windows, params)[0]


class CloseUp:
    """The close-up look as a pipeline stage (its own copy of the landmark model).

    ``scan_per_look`` ``None`` (stills): every window each look. In a stream, a look tries the
    window its last hand gives (tracking), the whole frame, and the next ``scan_per_look`` scan
    windows in turn, so a full scan is spread over several looks; and after a look that found
    nothing, the next one waits ``backoff_s`` of capture time.
    """

    def __init__(
        self, hand_model: Path, hands: HandsConfig, *, backoff_s: float = 0.0,
        scan_per_look: int | None = None, params: CloseUpParams | None = None,
    ) -> None:
        """Load the model (setup-path).

        Raises:
            ModelLoadError: the landmark model cannot be loaded from ``hand_model``.
        """
        self._model = LandmarkModel(hand_model)
        self._params = params or CloseUpParams(min_presence=hands.min_presence_confidence)
        self._scan_per_look = scan_per_look
        self._scan_next = 0
        self._scan: tuple[tuple[int, int], list[Window]] = ((0, 0), [])  # the last frame size's
        self._track: Window | None = None
        self.looks_run = 0  # frames looked at (diagnostics, tests)
        self._backoff = Backoff(backoff_s)

    def due(self, frame: Frame, hands: tuple[HandLandmarks, ...]) -> bool:
        """Whether this frame gets a close-up look: no hand found yet, and not backing off."""
        return not hands and self._backoff.ready(frame.t_capture)

    def _windows(self, width: int, height: int) -> list[Window]:
        if self._scan[0] != (width, height):  # a stream's frames keep their size
            self._scan = ((width, height), scan_windows(width, height, self._params))
        scan = self._scan[1]
        if self._scan_per_look is not None and scan:
            start = self._scan_next % len(scan)
            count = min(self._scan_per_look, len(scan))
            scan = [scan[(start + i) % len(scan)] for i in range(count)]
            self._scan_next = start + count
        tracked = [] if self._track is None else [self._track]
        return [*tracked, whole_frame(width, height), *scan]

    def find(self, frame: Frame) -> tuple[HandLandmarks, ...]:
        """The hand in ``frame`` the palm detector missed, if there is one (tick-path; call only
        when :meth:`due`).

        Raises:
            ModelError: the model failed.
        """
        self.looks_run += 1
        found, track = find_in_windows(
            frame.image_bgr, self._model, self._windows(frame.width, frame.height), self._params
        )
        if self._scan_per_look is not None:  # a stream: the next frame looks where the hand was
            self._track = track
        if not found:
            self._backoff.found_nothing(frame.t_capture)
        return found
