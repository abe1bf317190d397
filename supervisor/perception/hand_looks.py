"""The look cascade: the hands of one frame, looked for again where the first look missed them.

::

    HandLandmarker (first look) ─▶ second look around pose wrists without a hand (SecondLook)
                                 ─▶ no hand at all: the frame zoomed out (ZoomOut)
                                 ─▶ still none: the landmark model on the whole frame (CloseUp)
                                 ─▶ still none: the hand landmarker on tiles of the frame (FarLook)
    a hand of a still read as no gesture: read again on two more crops (Reread, :meth:`HandLooks.rereads`)

The second look needs the wrists of a pose at most two frames old; the zoom-out, close-up and far
looks run only when no earlier look found a hand, and after a look that found nothing each waits its
back-off (capture time) in a stream. Every hand carries the name of the look that found it.
"""

from __future__ import annotations

from pathlib import Path

from supervisor.config.perception import HandsConfig
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.close_up import CloseUp
from supervisor.perception.far_look import FarLook
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode
from supervisor.perception.reread import Reread
from supervisor.perception.second_look import SecondLook
from supervisor.perception.stage_timing import timed
from supervisor.perception.zoom_out import ZoomOut
from supervisor.proximity.landmarks import PoseLandmarks

#: In a stream, after a second look that found nothing, the next waits this long (capture time).
SECOND_LOOK_BACKOFF_S = 0.25
#: The same for the zoom-out look (a frame with no hand in view would otherwise pay for it every time).
ZOOM_OUT_BACKOFF_S = 0.25
#: The same for the close-up look.
CLOSE_UP_BACKOFF_S = 0.25
#: Scan windows a close-up look tries per frame in a stream (a full scan takes several looks).
CLOSE_UP_SCAN_PER_LOOK = 2
#: The same for the far look, and the tiles it tries per frame in a stream (15 tiles at 720 p).
FAR_LOOK_BACKOFF_S = 0.25
FAR_LOOK_SCAN_PER_LOOK = 3


class HandLooks:
    """Every look for the hands of a frame, each loaded once (setup-path). Not thread-safe."""

    def __init__(self, hand_model: Path, hands: HandsConfig, mode: RunMode, *, with_pose: bool) -> None:
        """Load the landmarkers of the looks ``hands`` enables (the second look only ``with_pose``).

        Raises:
            ModelError: a model cannot be loaded (what was loaded already is released).
        """
        stream = mode is RunMode.VIDEO
        self._first = HandLandmarkerEdge(hand_model, hands, mode)
        self._second: SecondLook | None = None
        self._zoom_out: ZoomOut | None = None
        self._close_up: CloseUp | None = None
        self._far: FarLook | None = None
        self._reread: Reread | None = None
        try:
            if with_pose and hands.second_look:
                backoff = SECOND_LOOK_BACKOFF_S if stream else 0.0
                self._second = SecondLook(hand_model, hands, backoff_s=backoff, mode=mode)
            if hands.zoom_out:
                self._zoom_out = ZoomOut(hand_model, hands, backoff_s=ZOOM_OUT_BACKOFF_S if stream else 0.0)
            if hands.close_up:
                self._close_up = CloseUp(
                    hand_model, hands, backoff_s=CLOSE_UP_BACKOFF_S if stream else 0.0,
                    scan_per_look=CLOSE_UP_SCAN_PER_LOOK if stream else None,
                )  # fmt: skip
            if hands.far:
                self._far = FarLook(hand_model, hands, backoff_s=FAR_LOOK_BACKOFF_S if stream else 0.0,
                                    scan_per_look=FAR_LOOK_SCAN_PER_LOOK if stream else None)
            if hands.reread and not stream:  # a stream re-reads on the next frame's tracking crop
                self._reread = Reread(hand_model, hands)
        except BaseException:  # what was loaded is released
            self.close()
            raise

    @property
    def has_second_look(self) -> bool:
        return self._second is not None

    @property
    def has_zoom_out(self) -> bool:
        return self._zoom_out is not None

    @property
    def has_close_up(self) -> bool:
        return self._close_up is not None

    @property
    def optional(self) -> tuple[str, ...]:
        """The optional looks loaded (the names :meth:`again` takes in ``off``)."""
        loaded = {"second_look": self._second, "zoom_out": self._zoom_out, "close_up": self._close_up,
                  "far": self._far}  # fmt: skip
        return tuple(name for name, look in loaded.items() if look is not None)

    def first(self, frame: Frame) -> tuple[HandLandmarks, ...]:
        """The hand landmarker's hands (the first look)."""
        return self._first.detect(frame)

    def again(
        self, frame: Frame, hands: tuple[HandLandmarks, ...], poses: list[PoseLandmarks],
        timings: dict[str, float],
        off: frozenset[str] = frozenset(),
    ) -> tuple[tuple[HandLandmarks, ...], tuple[str, ...]]:
        """All hands (the second look's appended, else the zoom-out's or close-up's) and their looks.

        ``poses`` are the persons of this frame or one at most two frames older (none when no
        such pose is known); ``off`` names looks shed for now (perception behind, see
        :mod:`~supervisor.perception.degrade`).
        """
        looks = ("first",) * len(hands)
        if self._second is not None and "second_look" not in off:
            with timed(timings, "second_look"):
                found = self._second.find(frame, hands, poses)
            hands, looks = (*hands, *found), (*looks, *("second",) * len(found))
        if self._zoom_out is not None and "zoom_out" not in off and self._zoom_out.due(frame, hands):
            with timed(timings, "zoom_out"):
                found = self._zoom_out.find(frame)
            hands, looks = found, ("zoom_out",) * len(found)
        if self._close_up is not None and "close_up" not in off and self._close_up.due(frame, hands):
            with timed(timings, "close_up"):
                found = self._close_up.find(frame)
            hands, looks = found, ("close_up",) * len(found)
        if self._far is not None and "far" not in off and self._far.due(frame, hands):
            with timed(timings, "far"):
                found = self._far.find(frame)
            hands, looks = found, ("far",) * len(found)
        return hands, looks

    def rereads(
        self, frame: Frame, hands: tuple[HandLandmarks, ...]
    ) -> tuple[tuple[HandLandmarks, ...], ...]:
        """Each hand's re-reads (:mod:`~supervisor.perception.reread`; none when it is off or in a
        stream)."""
        if self._reread is None:
            return ((),) * len(hands)
        return tuple(self._reread.reads(frame.image_bgr, hand) for hand in hands)

    def close(self) -> None:
        """Release every landmarker. Safe to call twice."""
        self._first.close()
        if self._second is not None:
            self._second.close()
        if self._zoom_out is not None:
            self._zoom_out.close()
        if self._far is not None:
            self._far.close()
        # CloseUp and Reread have no close(): their LiteRT interpreters are freed with the objects
