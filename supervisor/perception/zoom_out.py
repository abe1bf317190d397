"""A zoom-out look for a hand too close to the camera: the frame padded, then looked at again.

MediaPipe's palm detector misses hands that fill the frame or are cut by its edge: exactly a
person holding a stop hand up close to a robot's camera. Padding the frame by ``pad_fraction``
of its larger side on every side (black, or the edge pixels repeated outwards) makes the same
hand a smaller part of a larger image, which the detector finds (docs/recognition.md:
measured on both development sets, the fraction and border chosen leave-one-source-out with the
close-up look after this one).

It runs only when every earlier look (the whole frame, the second look around the pose's
wrists) found no hand at all, and the close-up look runs when it finds none either; its
landmarks are mapped back into the frame, so everything downstream sees an ordinary hand
(classified like any other). A hand whose landmarks lie mostly in the padding is not in the
frame and is dropped.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import cv2
import numpy as np

from supervisor.config.perception import HandsConfig
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.backoff import Backoff
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode
from supervisor.perception.second_look import Image, mapped_to_frame


class Border(StrEnum):
    """What fills the padding."""

    REPLICATE = "replicate"  # the frame's edge pixels repeated outwards
    BLACK = "black"


#: Runs the hand landmarker on one (padded) image and returns the hands found in it.
HandDetector = Callable[[Image], Sequence[HandLandmarks]]
_CV_BORDER = {Border.REPLICATE: cv2.BORDER_REPLICATE, Border.BLACK: cv2.BORDER_CONSTANT}


@dataclass(frozen=True, slots=True)
class ZoomOutParams:
    """How far to zoom out (the choice measured in docs/recognition.md)."""

    pad_fraction: float = 0.25  # padding on each side, in the frame's larger side
    border: Border = Border.BLACK
    min_inside_fraction: float = 0.5  # of a found hand's landmarks that must lie in the frame


def padded(image: Image, params: ZoomOutParams) -> tuple[Image, int]:
    """``image`` with its padding, and the padding's width in pixels."""
    pad = round(params.pad_fraction * max(image.shape[:2]))
    out = cv2.copyMakeBorder(image, pad, pad, pad, pad, _CV_BORDER[params.border], value=(0, 0, 0))
    return np.asarray(out, dtype=np.uint8), pad


def in_frame(hand: HandLandmarks, pad: int, width: int, height: int) -> HandLandmarks:
    """A hand found in the padded image, in the frame's coordinates (a shift by the padding)."""
    shift = np.array([[1.0, 0.0, -pad], [0.0, 1.0, -pad]], dtype=np.float64)
    return mapped_to_frame(hand, shift, width, height)


def zoom_out_look(
    image: Image, detect: HandDetector, params: ZoomOutParams = ZoomOutParams()
) -> tuple[HandLandmarks, ...]:
    """Hands found in the padded ``image``, in ``image``'s coordinates (may be empty).

    ``detect`` raises what the landmarker raises (a ``ModelError``); it is called once.
    """
    height, width = image.shape[:2]
    big, pad = padded(image, params)
    hands = (in_frame(h, pad, width, height) for h in detect(big))
    return tuple(h for h in hands if h.inside_fraction() >= params.min_inside_fraction)


class ZoomOut:
    """The zoom-out look as a pipeline stage: its own hand landmarker (IMAGE mode).

    In a stream with no hand in view, it would cost a landmarker run on every frame; after a
    look that found nothing, the next one waits ``backoff_s`` of capture time (0 for stills).
    """

    def __init__(
        self,
        hand_model: Path,
        hands: HandsConfig,
        params: ZoomOutParams = ZoomOutParams(),
        *,
        backoff_s: float = 0.0,
    ) -> None:
        """Load the landmarker (setup-path).

        Raises:
            ModelLoadError: MediaPipe cannot load ``hand_model``.
        """
        self._params = params
        self._edge = HandLandmarkerEdge(hand_model, hands, RunMode.IMAGE)
        self.looks_run = 0  # times the landmarker looked at a padded frame (diagnostics, tests)
        self._backoff = Backoff(backoff_s)

    def due(self, frame: Frame, hands: Sequence[HandLandmarks]) -> bool:
        """Whether this frame gets a zoom-out look: no hand found yet, and not backing off."""
        return not hands and self._backoff.ready(frame.t_capture)

    def find(self, frame: Frame) -> tuple[HandLandmarks, ...]:
        """Hands in the zoomed-out ``frame`` (tick-path; call only when :meth:`due`).

        Raises:
            ModelError: the landmarker failed.
        """
        self.looks_run += 1

        def detect(image: Image) -> Sequence[HandLandmarks]:
            return self._edge.detect(Frame(image, frame.t_capture, frame.index))

        found = zoom_out_look(frame.image_bgr, detect, self._params)
        if not found:
            self._backoff.found_nothing(frame.t_capture)
        return found

    def close(self) -> None:
        self._edge.close()
