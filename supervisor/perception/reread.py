"""The re-read look: a found hand read again by the landmark model on two more crops of it.

The crops (:mod:`supervisor.gestures.reread` says why and how their answers are combined):

1. the crop MediaPipe's tracking derives from the hand's landmarks
   (:func:`~supervisor.perception.close_up.hand_rect`: the hand turned wrist-to-fingers up, twice
   its size), which is what the hand landmarker would read in the next frame of a stream;
2. the same crop mirrored: the model reads the mirror image, and its landmarks are mirrored back.

The model runs through LiteRT on the bundle's landmark model, as in the close-up look. A read in
which the model's hand-presence score is below ``min_presence_confidence`` is dropped (and with
it the agreement the classifier needs). The landmarks go back into the frame's coordinates, so
the classifier measures them like the first read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from supervisor.config.perception import HandsConfig
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.close_up import INPUT_PX, LandmarkModel, hand_rect
from supervisor.perception.second_look import Image, mapped_to_frame, square_crop, warp_square


def mirrored(hand: HandLandmarks) -> HandLandmarks:
    """``hand`` as found in its image mirrored left to right, put back (and the other way)."""
    image, world = hand.image.copy(), hand.world.copy()
    image[:, 0] = 1.0 - image[:, 0]
    world[:, 0] = -world[:, 0]
    other = "Left" if hand.handedness == "Right" else "Right"
    return HandLandmarks(image, world, other, hand.handedness_score, hand.image_width, hand.image_height)


class Reread:
    """The re-read look (its own copy of the landmark model). Not thread-safe."""

    def __init__(self, hand_model: Path, hands: HandsConfig) -> None:
        """Load the model (setup-path).

        Raises:
            ModelLoadError: the landmark model cannot be loaded from ``hand_model``.
        """
        self._model = LandmarkModel(hand_model)
        self._min_presence = hands.min_presence_confidence

    def reads(self, image_bgr: Image, hand: HandLandmarks) -> tuple[HandLandmarks, ...]:
        """``hand`` read on its tracking crop and on that crop mirrored, in the frame's
        coordinates; a read without a hand present is left out (the still path).

        Raises:
            ModelError: the model failed.
        """
        height, width = image_bgr.shape[:2]
        window = square_crop(*hand_rect(hand), INPUT_PX)
        # the crop turned RGB, not the frame: a still has several hands and millions of pixels
        crop = np.ascontiguousarray(warp_square(image_bgr, window, INPUT_PX)[:, :, ::-1])
        found = []
        for mirror in (False, True):
            out = self._model.run(np.ascontiguousarray(crop[:, ::-1]) if mirror else crop)
            if out.presence >= self._min_presence:
                read = mirrored(out.hand) if mirror else out.hand
                found.append(mapped_to_frame(read, window, width, height))
        return tuple(found)
