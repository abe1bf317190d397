"""The far look's tiles, and what it keeps of the hands a (fake) landmarker finds in them."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import pytest

from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.far_look import FarLookParams, far_look, tiles


def test_a_720p_frame_is_covered_by_overlapping_tiles_of_half_its_height() -> None:
    every = tiles(1280, 720)
    assert {side for _, _, side in every} == {360}
    assert len(every) == 5 * 3
    covered = np.zeros((720, 1280), dtype=bool)
    for x0, y0, side in every:
        assert 0 <= x0 <= 1280 - side and 0 <= y0 <= 720 - side
        covered[y0 : y0 + side, x0 : x0 + side] = True
    assert covered.all()
    # neighbours share a third of a tile, so a hand up to 120 px lies whole in one of them
    xs = sorted({x0 for x0, _, _ in every})
    assert min(b - a for a, b in itertools.pairwise(xs)) <= 240


def test_a_small_frame_gets_no_tiles() -> None:
    assert tiles(640, 470) == []  # tiles under 240 px: the frame is already at the detector's scale
    assert tiles(640, 480)


def _hand_in_tile(cx: float, cy: float, size: float, side: int) -> HandLandmarks:
    rng = np.random.default_rng(1)
    image = np.zeros((21, 3))
    image[:, 0] = (cx + rng.uniform(-size / 2, size / 2, 21)) / side
    image[:, 1] = (cy + rng.uniform(-size / 2, size / 2, 21)) / side
    return HandLandmarks(image, np.zeros((21, 3)), "Right", 0.9, side, side)


def test_hands_come_back_in_frame_pixels_once_and_cut_ones_are_dropped() -> None:
    frame = np.zeros((720, 1280, 3), dtype=np.uint8)
    every = tiles(1280, 720)
    seen: list[int] = []

    def detect(tile: np.ndarray) -> Sequence[HandLandmarks]:
        seen.append(len(seen))
        index = len(seen) - 1
        x0, y0, side = every[index]
        # a hand at frame (700, 300), 60 px: whole in several tiles; one tile holds a cut hand
        cx, cy = 700 - x0, 300 - y0
        hands = []
        if -30 <= cx <= side + 30 and -30 <= cy <= side + 30:
            hands.append(_hand_in_tile(cx, cy, 60, side))
        if index == 0:
            hands.append(_hand_in_tile(side - 5, side / 2, 60, side))  # mostly outside tile 0
        return hands

    found, first = far_look(frame, detect)
    assert len(seen) == len(every)
    assert len(found) == 1
    centre = found[0].image_px.mean(axis=0)
    assert centre == pytest.approx([700, 300], abs=20)
    assert found[0].image_width == 1280 and found[0].image_height == 720
    assert first is not None
    x0, y0, side = every[first]
    assert x0 <= 670 and x0 + side >= 730 and y0 <= 270 and y0 + side >= 330  # the hand lies whole in it


def test_only_the_tiles_asked_for_are_looked_at() -> None:
    frame = np.zeros((720, 1280, 3), dtype=np.uint8)
    looked: list[np.ndarray] = []

    def detect(tile: np.ndarray) -> Sequence[HandLandmarks]:
        looked.append(tile)
        return []

    found, first = far_look(frame, detect, FarLookParams(), order=[4, 0])
    assert (found, first) == ((), None)
    assert len(looked) == 2 and all(t.shape == (360, 360, 3) for t in looked)
