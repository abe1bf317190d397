"""A background reader that keeps only the newest frame and notices when a source stalls.

``FrameSource.read`` blocks inside OpenCV, so a camera that stops delivering cannot be timed out
from the reading thread. :class:`FrameGrabber` reads on its own thread, keeps only the newest
frame (older ones are counted as dropped: perception should always see the freshest image), and
:meth:`FrameGrabber.health` reports a stall once no frame arrived for ``timeout_s``. Read errors
and the end of a finite source are reported the same way, never raised into the caller.

File sources are paced to their media time (``realtime=True``) and re-timed onto the grabber's
clock, so a video behaves like a camera in the daemon: ``t_capture = start + media time``. A frame
decoded later than its time (a loaded machine) is stamped when it arrives and the rest of the
video slips with it, as a camera's late frame would: its age never grows with the lag.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from supervisor.perception.frames import Frame, FrameSource

_log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class GrabberHealth:
    """State of the grabber at one instant."""

    stalled: bool  # no frame for longer than the timeout (includes "not a single frame yet")
    finished: bool  # a finite source reached its end
    error: str | None  # the read error that ended the source, if any
    frames: int  # frames received
    dropped: int  # frames replaced by a newer one before anyone took them
    age_s: float | None  # time since the newest frame arrived


class FrameGrabber:
    """Reads a :class:`FrameSource` on a daemon thread. Thread-safe; tick-path methods never block."""

    def __init__(
        self,
        source: FrameSource,
        timeout_s: float,
        *,
        realtime: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._source = source
        self._timeout = timeout_s
        self._realtime = (not source.live) if realtime is None else realtime
        self._clock = clock
        self._cond = threading.Condition()
        self._latest: Frame | None = None
        self._taken_index = -1
        self._last_arrival: float | None = None
        self._started_at: float | None = None
        self._finished = False
        self._error: str | None = None
        self._frames = 0
        self._dropped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"grab:{source.name}", daemon=True)

    def start(self) -> FrameGrabber:
        """Start reading (setup-path)."""
        self._started_at = self._clock()
        self._thread.start()
        return self

    def _run(self) -> None:
        start = self._clock()
        media0: float | None = None
        try:
            while not self._stop.is_set():
                frame = self._source.read()
                if frame is None:
                    break
                if self._realtime:
                    media0 = frame.t_capture if media0 is None else media0
                    due = start + (frame.t_capture - media0)
                    delay = due - self._clock()
                    if delay > 0 and self._stop.wait(delay):
                        break
                    if delay < 0:  # decoded late: it arrives now, and the video slips with it
                        start -= delay
                        due -= delay
                    frame = replace(frame, t_capture=due)
                self._publish(frame)
        except Exception as exc:  # any read failure ends the source; health() reports it
            _log.error("frame source %s failed: %s", self._source.name, exc)
            with self._cond:
                self._error = f"{self._source.name}: {exc}"
        with self._cond:
            self._finished = True
            self._cond.notify_all()

    def _publish(self, frame: Frame) -> None:
        with self._cond:
            if self._latest is not None and self._latest.index > self._taken_index:
                self._dropped += 1
            self._latest = frame
            self._last_arrival = self._clock()
            self._frames += 1
            self._cond.notify_all()

    def next_frame(self, timeout: float) -> Frame | None:
        """Wait up to ``timeout`` seconds for a frame newer than the last one taken.

        Returns ``None`` on timeout or when the source has finished (check :meth:`health`).
        """
        with self._cond:
            self._cond.wait_for(
                lambda: self._finished
                or (self._latest is not None and self._latest.index > self._taken_index),
                timeout,
            )
            frame = self._latest
            if frame is None or frame.index <= self._taken_index:
                return None
            self._taken_index = frame.index
            return frame

    def health(self, now: float | None = None) -> GrabberHealth:
        """Health at ``now`` (the grabber's clock when omitted). Never blocks for long."""
        t = self._clock() if now is None else now
        with self._cond:
            reference = self._last_arrival if self._last_arrival is not None else self._started_at
            age = None if self._last_arrival is None else max(0.0, t - self._last_arrival)
            stalled = reference is None or (t - reference) > self._timeout
            return GrabberHealth(
                stalled=stalled or self._finished,
                finished=self._finished,
                error=self._error,
                frames=self._frames,
                dropped=self._dropped,
                age_s=age,
            )

    def close(self, join_timeout: float = 1.0) -> None:
        """Stop reading and release the source. A read stuck in the driver is abandoned."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(join_timeout)
        if self._thread.is_alive():
            _log.warning("frame source %s did not stop within %.1f s", self._source.name, join_timeout)
        else:
            self._source.close()
