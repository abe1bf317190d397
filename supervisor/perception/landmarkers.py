"""MediaPipe Tasks HandLandmarker and PoseLandmarker behind small edge classes.

Each edge turns a :class:`~supervisor.perception.frames.Frame` into the pure values the rest of
the project uses (:class:`~supervisor.gestures.landmarks.HandLandmarks`,
:class:`~supervisor.proximity.landmarks.PoseLandmarks`); MediaPipe objects never leave this
module. ``RunMode.VIDEO`` (streams, videos: tracking between frames, needs strictly increasing
millisecond timestamps, which :class:`_Timestamps` guarantees) or ``RunMode.IMAGE`` (stills: each
image on its own).

Creation is setup-path (loads the bundle, runs one warm-up inference with the native log
silenced) and raises :class:`~supervisor.errors.ModelError`. ``detect`` is tick-path;
a MediaPipe failure there also raises ``ModelError``, which the pipeline reports as the
``perception_error`` fault. Edges must be closed (context manager); any still open at interpreter
exit are closed by an ``atexit`` hook, because MediaPipe's own ``__del__`` fails once the
interpreter is tearing down.
"""

from __future__ import annotations

import atexit
import logging
import threading
import weakref
from enum import StrEnum
from pathlib import Path
from typing import Any, Generic, TypeVar

import cv2
import mediapipe as mp
import numpy as np
from mediapipe.tasks.python import BaseOptions, vision

from supervisor.config.perception import HandsConfig, PoseConfig
from supervisor.errors import ModelError, ModelLoadError
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.frames import Frame
from supervisor.perception.native_log import quiet_native_stderr, silence_python_loggers
from supervisor.proximity.landmarks import PoseLandmarks

_log = logging.getLogger(__name__)
_OPEN: weakref.WeakSet[_LandmarkerEdge[Any]] = weakref.WeakSet()


class RunMode(StrEnum):
    """MediaPipe running mode."""

    IMAGE = "image"
    VIDEO = "video"


class _Timestamps:
    """Strictly increasing integer milliseconds from capture times (VIDEO mode requires it)."""

    def __init__(self) -> None:
        self._last = -1

    def next(self, t_capture: float) -> int:
        ms = max(round(t_capture * 1000.0), self._last + 1)
        self._last = ms
        return ms


def _to_mp_image(frame: Frame, max_width_px: int | None = None) -> mp.Image:
    image = frame.image_bgr
    if max_width_px is not None and frame.width > max_width_px:
        # area averaging: MediaPipe's own resize to the detector's input aliases small people away
        height = max(1, round(frame.height * max_width_px / frame.width))
        shrunk = cv2.resize(image, (max_width_px, height), interpolation=cv2.INTER_AREA)
        image = shrunk.astype(np.uint8, copy=False)
    rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    return mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(rgb))


def _close_all_at_exit() -> None:
    for edge in list(_OPEN):
        edge.close()


_exit_hook_registered = False


def _register_exit_hook() -> None:
    # MediaPipe closes through a concurrent.futures executor, which refuses work once the
    # interpreter's thread shutdown has begun (before ``atexit``). threading's exit hooks run in
    # reverse order of registration, so registering after the first task exists (its executor
    # registered its own hook) lets this one run while the executor still works.
    global _exit_hook_registered  # noqa: PLW0603 - one process-wide hook
    if not _exit_hook_registered:
        getattr(threading, "_register_atexit", atexit.register)(_close_all_at_exit)
        _exit_hook_registered = True


CfgT = TypeVar("CfgT", HandsConfig, PoseConfig)


class _LandmarkerEdge(Generic[CfgT]):
    """Shared life cycle of the two edges."""

    what = "landmarker"

    def __init__(self, model_path: Path, cfg: CfgT, mode: RunMode = RunMode.VIDEO) -> None:
        """Load the bundle (``cfg``: the landmarker's options section).

        Raises:
            ModelLoadError: MediaPipe cannot load ``model_path`` (corrupt, or the wrong bundle).
        """
        self._cfg: CfgT = cfg
        silence_python_loggers()
        self.model_path = model_path
        self.mode = mode
        self._timestamps = _Timestamps()
        running = vision.RunningMode.VIDEO if mode is RunMode.VIDEO else vision.RunningMode.IMAGE
        base = BaseOptions(model_asset_path=str(model_path))
        with quiet_native_stderr():
            try:
                self._task: Any = self._create(base, running)
                # Warm-up: the first inference prints its native warnings here, not mid-run.
                blank = mp.Image(image_format=mp.ImageFormat.SRGB, data=np.zeros((64, 64, 3), np.uint8))
                self._run(blank, self._timestamps.next(0.0))
            except (RuntimeError, OSError, ValueError) as exc:
                raise ModelLoadError(
                    f"{self.what} model {model_path}: MediaPipe cannot load it ({exc}); "
                    f"is it a {self.what} .task bundle?"
                ) from exc
        self._closed = False
        _OPEN.add(self)
        _register_exit_hook()

    def _create(self, base: BaseOptions, running: vision.RunningMode) -> Any:
        raise NotImplementedError

    def _input_width_px(self) -> int | None:
        return None  # the model sees the frame as it is

    def _run(self, image: mp.Image, timestamp_ms: int) -> Any:
        if self.mode is RunMode.VIDEO:
            return self._task.detect_for_video(image, timestamp_ms)
        return self._task.detect(image)

    def _infer(self, frame: Frame) -> Any:
        if self._closed:
            raise ModelError(f"{self.what} {self.model_path}: used after close")
        try:
            image = _to_mp_image(frame, self._input_width_px())
            return self._run(image, self._timestamps.next(frame.t_capture))
        except (RuntimeError, ValueError, OSError) as exc:
            raise ModelError(f"{self.what} failed on frame {frame.index}: {exc}") from exc

    def close(self) -> None:
        """Release the MediaPipe graph. Safe to call twice."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        _OPEN.discard(self)
        try:
            with quiet_native_stderr():
                self._task.close()
        except (RuntimeError, ValueError) as exc:  # closing must never raise into a stop path
            _log.warning("closing %s failed: %s", self.what, exc)

    def __enter__(self) -> _LandmarkerEdge[CfgT]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class HandLandmarkerEdge(_LandmarkerEdge[HandsConfig]):
    """MediaPipe HandLandmarker: up to ``cfg.num_hands`` hands per frame (``cfg``: HandsConfig)."""

    what = "hand landmarker"

    def _create(self, base: BaseOptions, running: vision.RunningMode) -> Any:
        options = vision.HandLandmarkerOptions(
            base_options=base,
            running_mode=running,
            num_hands=self._cfg.num_hands,
            min_hand_detection_confidence=self._cfg.min_detection_confidence,
            min_hand_presence_confidence=self._cfg.min_presence_confidence,
            min_tracking_confidence=self._cfg.min_tracking_confidence,
        )
        return vision.HandLandmarker.create_from_options(options)

    def detect(self, frame: Frame) -> tuple[HandLandmarks, ...]:
        """Hands in ``frame`` (tick-path).

        Raises:
            ModelError: MediaPipe failed on this frame.
        """
        result = self._infer(frame)
        hands: list[HandLandmarks] = []
        for image_lms, world_lms, categories in zip(
            result.hand_landmarks, result.hand_world_landmarks, result.handedness, strict=False
        ):
            best = max(categories, key=lambda c: c.score or 0.0)
            hands.append(
                HandLandmarks(
                    image=np.array([(p.x, p.y, p.z) for p in image_lms], dtype=np.float64),
                    world=np.array([(p.x, p.y, p.z) for p in world_lms], dtype=np.float64),
                    handedness=best.category_name or "Right",
                    handedness_score=float(min(1.0, max(0.0, best.score or 0.0))),
                    image_width=frame.width,
                    image_height=frame.height,
                )
            )
        return tuple(hands)


class PoseLandmarkerEdge(_LandmarkerEdge[PoseConfig]):
    """MediaPipe PoseLandmarker: up to ``cfg.num_poses`` people per frame (``cfg``: PoseConfig)."""

    what = "pose landmarker"

    def _input_width_px(self) -> int | None:
        # landmarks are normalised, so they come back in the frame's own pixels all the same
        return self._cfg.input_width_px

    def _create(self, base: BaseOptions, running: vision.RunningMode) -> Any:
        options = vision.PoseLandmarkerOptions(
            base_options=base,
            running_mode=running,
            num_poses=self._cfg.num_poses,
            min_pose_detection_confidence=self._cfg.min_detection_confidence,
            min_pose_presence_confidence=self._cfg.min_presence_confidence,
            min_tracking_confidence=self._cfg.min_tracking_confidence,
        )
        return vision.PoseLandmarker.create_from_options(options)

    def detect(self, frame: Frame) -> tuple[PoseLandmarks, ...]:
        """People in ``frame`` (tick-path).

        Raises:
            ModelError: MediaPipe failed on this frame.
        """
        result = self._infer(frame)
        worlds = list(result.pose_world_landmarks or [])
        people: list[PoseLandmarks] = []
        for i, image_lms in enumerate(result.pose_landmarks):
            people.append(
                PoseLandmarks.from_task_landmarks(
                    image_lms, worlds[i] if i < len(worlds) else None, frame.width, frame.height
                )
            )
        return tuple(people)
