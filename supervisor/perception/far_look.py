"""A far look for an operator's hand too small for the palm detector in the whole frame.

The operator commands the robot from 1.5-4 m. At 3 m a palm is about 35 px long in a 1280x720
frame, and MediaPipe's palm detector sees the whole frame shrunk to its 192 px input: the palm
becomes 5 px and is not found. The second look finds such hands only where the pose found the
person. This look needs no pose: it gives the hand landmarker (palm detector, then landmarks)
overlapping square **tiles** of the frame, each ``tile_fraction`` of the frame's shorter side
(360 px at 720 p, so the palm is about 18 px at the detector's input), overlapping by
``overlap`` of a tile, and maps what it finds back into the frame.

It runs only when no other look found a hand (last in the cascade: a photo or frame in which an
earlier look finds a hand is read exactly as before), and only on frames large enough for tiles
of ``min_tile_px``: a small frame is already at the detector's scale. Hands whose landmarks lie
mostly outside their tile are cut by its edge and dropped (an overlapping tile holds them
whole); of hands found twice, the one most inside its tile is kept. Measured with ``evaluate
--distance`` (docs/recognition.md).

A still gets every tile. In a stream a look first tries the tile that held the last hand found,
alone (an operator who stands still stays in it: one landmarker run per frame), and otherwise
``scan_per_look`` tiles, going on where the last scan stopped; after a look that found nothing
the next waits its back-off.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from supervisor.config.perception import HandsConfig
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.backoff import Backoff
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode
from supervisor.perception.second_look import Image, mapped_to_frame

#: Runs the hand landmarker on one tile and returns the hands found in it.
TileDetector = Callable[[Image], Sequence[HandLandmarks]]


@dataclass(frozen=True, slots=True)
class FarLookParams:
    """Tile size and overlap (docs/recognition.md)."""

    tile_fraction: float = 0.5  # tile side, of the frame's shorter side
    overlap: float = 1.0 / 3.0  # of a tile, shared with the next one
    min_tile_px: int = 240  # smaller frames get no far look
    min_inside_fraction: float = 0.8  # of a found hand's landmarks inside its tile


def tiles(width: int, height: int, params: FarLookParams = FarLookParams()) -> list[tuple[int, int, int]]:
    """The tiles of a ``width`` x ``height`` frame as ``(x0, y0, side)``, row by row; none when
    the tiles would be smaller than ``params.min_tile_px``."""
    side = round(params.tile_fraction * min(width, height))
    if side < params.min_tile_px:
        return []
    stride = max(1, round(side * (1.0 - params.overlap)))

    def starts(length: int) -> list[int]:
        last = length - side
        return sorted({*range(0, last + 1, stride), last})

    return [(x0, y0, side) for y0 in starts(height) for x0 in starts(width)]


def _overlaps(a: HandLandmarks, b: HandLandmarks) -> bool:
    ax, ay, aw, ah = a.bbox_px()
    bx, by, bw, bh = b.bbox_px()
    ix = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    iy = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    return ix * iy > 0.5 * max(1.0, min(aw * ah, bw * bh))


def far_look(
    image: Image,
    detect: TileDetector,
    params: FarLookParams = FarLookParams(),
    order: Sequence[int] | None = None,
) -> tuple[tuple[HandLandmarks, ...], int | None]:
    """Hands found in the tiles of ``image`` (``order``: which tiles, by index; default all), in
    the frame's coordinates, and the index of the tile that held the first one kept.

    ``detect`` raises what the landmarker raises (a ``ModelError``); it is called once per tile.
    """
    height, width = image.shape[:2]
    every = tiles(width, height, params)
    candidates: list[tuple[float, int, HandLandmarks]] = []
    for index in order if order is not None else range(len(every)):
        x0, y0, side = every[index]
        tile = np.ascontiguousarray(image[y0 : y0 + side, x0 : x0 + side])
        for hand in detect(tile):
            inside = hand.inside_fraction()
            if inside >= params.min_inside_fraction:
                shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0]], dtype=np.float64)
                candidates.append((inside, index, mapped_to_frame(hand, shift, width, height)))
    kept: list[HandLandmarks] = []
    first_tile = None
    for _, index, hand in sorted(candidates, key=lambda c: -c[0]):
        if not any(_overlaps(hand, other) for other in kept):
            kept.append(hand)
            first_tile = index if first_tile is None else first_tile
    return tuple(kept), first_tile


class FarLook:
    """The far look as a pipeline stage: its own hand landmarker (IMAGE mode, every tile alone)."""

    def __init__(
        self,
        hand_model: Path,
        hands: HandsConfig,
        params: FarLookParams = FarLookParams(),
        *,
        backoff_s: float = 0.0,
        scan_per_look: int | None = None,
    ) -> None:
        """Load the landmarker (setup-path). ``scan_per_look`` None: every tile (stills).

        Raises:
            ModelLoadError: MediaPipe cannot load ``hand_model``.
        """
        self._params = params
        self._edge = HandLandmarkerEdge(hand_model, hands, RunMode.IMAGE)
        self._backoff = Backoff(backoff_s)
        self._scan_per_look = scan_per_look
        self._next = 0  # where the stream's scan goes on
        self._last_found: int | None = None  # the tile that held the last hand found
        self.tiles_run = 0  # tiles the landmarker has looked at (diagnostics, tests)

    def due(self, frame: Frame, hands: Sequence[HandLandmarks]) -> bool:
        """Whether this frame gets a far look: no hand found yet, large enough, not backing off."""
        height, width = frame.image_bgr.shape[:2]
        return (not hands and self._backoff.ready(frame.t_capture)
                and bool(tiles(width, height, self._params)))

    def _scan(self, count: int) -> list[int] | None:
        """The tiles of this look's scan: all (stills), else the next ``scan_per_look``."""
        if self._scan_per_look is None:
            return None
        order = []
        for _ in range(min(self._scan_per_look, count)):
            index = self._next % count
            self._next = index + 1
            order.append(index)
        return order

    def find(self, frame: Frame) -> tuple[HandLandmarks, ...]:
        """Hands in the frame's tiles (tick-path; call only when :meth:`due`).

        In a stream, the tile that held the last hand is looked at first, alone: an operator who
        stands still costs one landmarker run per frame; only when it holds no hand does the
        look go on with the scan.

        Raises:
            ModelError: the landmarker failed.
        """
        height, width = frame.image_bgr.shape[:2]
        count = len(tiles(width, height, self._params))

        def detect(tile: Image) -> Sequence[HandLandmarks]:
            self.tiles_run += 1
            return self._edge.detect(Frame(tile, frame.t_capture, frame.index))

        found: tuple[HandLandmarks, ...] = ()
        tile: int | None = None
        if self._scan_per_look is not None and self._last_found is not None and self._last_found < count:
            found, tile = far_look(frame.image_bgr, detect, self._params, [self._last_found])
        if not found:
            found, tile = far_look(frame.image_bgr, detect, self._params, self._scan(count))
        self._last_found = tile
        if not found:
            self._backoff.found_nothing(frame.t_capture)
        return found

    def close(self) -> None:
        self._edge.close()
