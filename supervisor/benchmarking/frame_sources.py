"""Frame sources for ``bench`` and the soak: a video played in a loop, and the built-in clip.

:class:`LoopingSource` reopens a finite source when it ends, with indices and media times running
on, so a 30-second video becomes a 10-minute camera; :class:`PacedSource` re-times any source to
a camera's rate (``bench --paced``). :class:`BuiltinClip` renders the embedded
default: 1280×720 at 30 frames/s, a textured background with a moving silhouette drawn in code
(no file ships with the package). The models find no hand or person in it, so on the clip every
frame pays for the detectors (hands: the palm detector; pose: the person detector) and nothing
for landmarks; real footage (``--video``, ``--camera``) measures both.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from supervisor.perception.frames import Frame, FrameSource, ImageBGR

BUILTIN_SIZE = (1280, 720)
BUILTIN_FPS = 30.0


class LoopingSource(FrameSource):
    """``open_once()`` again and again; ``None`` only when a fresh copy yields nothing."""

    def __init__(self, open_once: Callable[[], FrameSource]) -> None:
        self._open = open_once
        self._source = open_once()
        self.name = f"loop:{self._source.name}"
        self.live = self._source.live
        self.nominal_fps = self._source.nominal_fps
        self._index = 0
        self._offset = 0.0  # media time at which the current pass started
        self._last_t = 0.0

    def read(self) -> Frame | None:
        frame = self._source.read()
        if frame is None:
            self._source.close()
            self._source = self._open()
            self._offset = self._last_t + 1.0 / (self.nominal_fps or BUILTIN_FPS)
            frame = self._source.read()
            if frame is None:
                return None
        t = frame.t_capture if self.live else self._offset + frame.t_capture
        self._last_t = t
        out = Frame(frame.image_bgr, t, self._index)
        self._index += 1
        return out

    def close(self) -> None:
        self._source.close()


class PacedSource(FrameSource):
    """``source`` re-timed to ``fps``: frame *k* is due at media time *k* / ``fps``, which the
    grabber plays in real time like a camera (a frame perception has not taken when the next
    one is due is dropped; a frame decoded late slips the rest, as a camera's late frame)."""

    def __init__(self, source: FrameSource, fps: float) -> None:
        self._source = source
        self.name = f"paced:{fps:g}:{source.name}"
        self.live = False
        self.nominal_fps = fps
        self._period = 1.0 / fps
        self._index = 0

    def read(self) -> Frame | None:
        frame = self._source.read()
        if frame is None:
            return None
        out = Frame(frame.image_bgr, self._index * self._period, self._index)
        self._index += 1
        return out

    def close(self) -> None:
        self._source.close()


class BuiltinClip(FrameSource):
    """The embedded default: ``seconds`` of a rendered 1280×720 clip at 30 frames/s."""

    name = "builtin:clip"

    def __init__(self, seconds: float = 10.0) -> None:
        self.nominal_fps = BUILTIN_FPS
        self.frame_count = max(1, round(seconds * BUILTIN_FPS))
        width, height = BUILTIN_SIZE
        rng = np.random.default_rng(12)  # fixed: every run renders the same frames
        noise = rng.integers(0, 60, (height // 8, width // 8, 3), dtype=np.uint8)
        base = cv2.resize(noise, (width, height), interpolation=cv2.INTER_LINEAR)
        ramp = np.linspace(60, 170, width, dtype=np.float32)[None, :, None]
        self._background: ImageBGR = np.clip(base + ramp, 0, 255).astype(np.uint8)
        self._index = 0

    def read(self) -> Frame | None:
        if self._index >= (self.frame_count or 0):
            return None
        i = self._index
        image = self._background.copy()
        x = 200 + int(800 * (0.5 + 0.5 * np.sin(i / 45.0)))
        cv2.ellipse(image, (x, 260), (45, 55), 0, 0, 360, (90, 120, 170), -1)  # head
        cv2.rectangle(image, (x - 80, 320), (x + 80, 620), (60, 60, 140), -1)  # body
        frame = Frame(image, i / BUILTIN_FPS, i)
        self._index += 1
        return frame
