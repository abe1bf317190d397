"""The tap that turns what the daemon sees and decides into recorder messages.

:class:`Capture` is three things at once, each called where that thing happens:

* a loop observer (``on_tick``, the loop thread): the tick's state, command, evidence, inputs,
  persons, events and pose, plus the CAN frames the tick read and wrote, stamped with its time;
* a drive-edge frame tap (``on_message_received``, the loop thread: ``DriveBus`` reads and sends
  there): every CAN frame in and out;
* a perception tap (``on_frame``, the perception thread): the landmarks of every processed
  frame, and the newest frame kept for the encoder.

A thread of its own shrinks and JPEG-encodes the newest frame at ``frame_rate_hz``, so neither
the tick nor the perception thread pays for it. Every message goes to each sink's ``offer``
(the ring buffer of the recorder, the live view's queue), which must not block.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

from supervisor.recording.messages import (
    Item,
    JpegFrame,
    WallTime,
    can_item,
    frame_items,
    landmarks_item,
    tick_items,
)

if TYPE_CHECKING:
    import can

    from supervisor.perception.frames import Frame
    from supervisor.perception.pipeline import PerceptionResult
    from supervisor.runtime.control_loop import TickRecord

log = logging.getLogger(__name__)
MAX_FRAMES_PER_TICK = 4000  # CAN frames held for one tick; a flood beyond it is counted, not kept


class Sink(Protocol):
    """Where messages go; ``offer`` is called from several threads and must not block."""

    def offer(self, items: Sequence[Item]) -> None: ...


class Capture:
    """Loop observer + CAN frame tap + perception tap (see the module docstring)."""

    def __init__(self, sinks: Sequence[Sink], *, frame_rate_hz: float, frame_width_px: int,
                 jpeg_quality: int) -> None:  # fmt: skip
        self.sinks = list(sinks)
        self.frame_rate_hz = frame_rate_hz
        self.frame_width_px = frame_width_px
        self.jpeg_quality = jpeg_quality
        self.wall = WallTime(time.time() - time.monotonic())
        self._clock_checked = False
        self._last_now: float | None = None
        self._pending_can: list[can.Message] = []
        self._last_evidence_t: float | None = None
        self._newest: tuple[Frame, PerceptionResult] | None = None
        self._slot_lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.counters = {"can_dropped": 0, "frames_encoded": 0, "encode_errors": 0}

    # --- loop thread ----------------------------------------------------------------------
    def on_tick(self, record: TickRecord) -> None:
        """Tick-path: builds a handful of small dicts and hands them on."""
        if not self._clock_checked:
            self._clock_checked = True
            # a simulated clock (demo) starts near 0: its wall time is counted from now
            if abs(record.now - time.monotonic()) > 1.0:
                self.wall = WallTime(time.time() - record.now)
        new_evidence = record.sample.evidence_t != self._last_evidence_t
        self._last_evidence_t = record.sample.evidence_t
        items = tick_items(record, self.wall, new_evidence=new_evidence)
        frames, self._pending_can = self._pending_can, []
        # the frames read and written in this tick carry its time (their bus stamps stay inside)
        items.extend(can_item(msg, record.now, self.wall) for msg in frames)
        self._last_now = record.now
        self._offer(items)

    def on_message_received(self, msg: can.Message) -> None:
        """The drive edge's frame tap (every frame read and sent)."""
        if len(self._pending_can) < MAX_FRAMES_PER_TICK:
            self._pending_can.append(msg)
        else:
            self.counters["can_dropped"] += 1

    # --- perception thread ----------------------------------------------------------------
    def on_frame(self, frame: Frame, result: PerceptionResult) -> None:
        """A processed frame: its landmarks now, the image to the encoder (newest only)."""
        self._offer([landmarks_item(result, frame.width, frame.height, self.wall)])
        if self.frame_rate_hz > 0:
            with self._slot_lock:
                self._newest = (frame, result)
            self._wake.set()

    # --- encoder thread -------------------------------------------------------------------
    def start(self) -> Capture:
        if self.frame_rate_hz > 0 and self._thread is None:
            self._thread = threading.Thread(target=self._encode_frames, name="recorder-frames", daemon=True)
            self._thread.start()
        return self

    def _encode_frames(self) -> None:
        period = 1.0 / self.frame_rate_hz
        next_due = 0.0
        while not self._stop.is_set():
            self._wake.wait(0.5)
            self._wake.clear()
            wait = next_due - time.monotonic()
            if wait > 0 and self._stop.wait(wait):
                return
            with self._slot_lock:
                newest, self._newest = self._newest, None
            if newest is None:
                continue
            next_due = time.monotonic() + period
            try:
                self._offer(self._encode(*newest))
            except Exception:  # a frame that cannot be encoded is lost, never the recorder
                self.counters["encode_errors"] += 1
                if self.counters["encode_errors"] == 1:
                    log.exception("recorder: a camera frame could not be encoded")

    def _encode(self, frame: Frame, result: PerceptionResult) -> list[Item]:
        import cv2  # noqa: PLC0415

        from supervisor.recording.messages import landmarks_payload  # noqa: PLC0415

        image: Any = frame.image_bgr
        h, w = image.shape[:2]
        width = min(self.frame_width_px, w)
        height = max(1, round(h * width / w))
        if width != w:
            image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise ValueError("cv2.imencode refused the frame")
        self.counters["frames_encoded"] += 1
        kept = JpegFrame(jpeg.tobytes(), width, height, frame.index)
        return frame_items(kept, landmarks_payload(result, width, height), frame.t_capture, self.wall)

    def _offer(self, items: Sequence[Item]) -> None:
        for sink in self.sinks:
            sink.offer(items)

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(2.0)
