"""One model on its own thread, always on the newest frame it was given.

The perception thread hands every frame to the worker (:meth:`NewestFrameWorker.submit`), runs
its own model meanwhile, then collects the worker's answer (:meth:`NewestFrameWorker.collect`).
MediaPipe releases the GIL while it infers, so the two models run on two cores at once.

Newest-frame policy, as in the grabber: the worker has one slot. A frame submitted while the
worker is still busy waits in it; a newer one replaces it (counted in ``skipped``). No frame is
ever worked on twice; results come out in the order of submission (each submission gets a
ticket, so stills that all say frame 0 work too). When the worker is slower than the
frames, it therefore works on every second (third, ...) frame, and :meth:`collect` returns the
newest finished result, which names its own frame: the caller carries that frame's capture time
as the age of the result. Never a stale result presented as new, never a queue that grows.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from supervisor.perception.frames import Frame

R = TypeVar("R")
_log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class WorkerResult(Generic[R]):
    """What the worker made of one frame: a value, or the exception it raised."""

    ticket: int  # what submit() returned for the frame
    frame_index: int
    t_capture: float
    value: R | None
    error: Exception | None
    busy_s: float  # wall time spent on this frame


@dataclass(frozen=True, slots=True)
class WorkerStats:
    """Counters of one worker."""

    done: int  # frames worked on
    skipped: int  # frames replaced by a newer one before the worker took them
    busy: bool  # working on a frame right now


class NewestFrameWorker(Generic[R]):
    """Runs ``work(frame)`` on a daemon thread; thread-safe, ``submit`` and ``collect`` never block
    longer than asked."""

    def __init__(self, name: str, work: Callable[[Frame], R]) -> None:
        self._work = work
        self._cond = threading.Condition()
        self._pending: tuple[int, Frame] | None = None
        self._newest: WorkerResult[R] | None = None
        self._collected = -1  # ticket of the newest result collected
        self._tickets = 0
        self._done = 0
        self._skipped = 0
        self._busy = False
        self._stop = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, frame: Frame) -> int:
        """Give the worker ``frame``; returns its ticket (for :meth:`collect`)."""
        with self._cond:
            if self._pending is not None:
                self._skipped += 1
            ticket = self._tickets
            self._tickets += 1
            self._pending = (ticket, frame)
            self._cond.notify_all()
            return ticket

    def collect(self, ticket: int, timeout_s: float) -> WorkerResult[R] | None:
        """The newest result not collected before, after waiting up to ``timeout_s`` for the
        one of ``ticket``. ``None`` when nothing new has finished (the worker is behind or
        stalled): the caller keeps its previous result, and that result's age."""
        with self._cond:
            self._cond.wait_for(
                lambda: self._newest is not None and self._newest.ticket >= ticket, max(0.0, timeout_s)
            )
            newest = self._newest
            if newest is None or newest.ticket <= self._collected:
                return None
            self._collected = newest.ticket
            return newest

    def stats(self) -> WorkerStats:
        with self._cond:
            return WorkerStats(self._done, self._skipped, self._busy)

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._stop or self._pending is not None)
                if self._stop:
                    return
                pending, self._pending = self._pending, None
                self._busy = True
            assert pending is not None
            ticket, frame = pending
            start = time.perf_counter()
            value: R | None = None
            error: Exception | None = None
            try:
                value = self._work(frame)
            except Exception as exc:  # handed to the caller, which reports it as a fault
                error = exc
            busy_s = time.perf_counter() - start
            result = WorkerResult(ticket, frame.index, frame.t_capture, value, error, busy_s)
            with self._cond:
                self._newest = result
                self._done += 1
                self._busy = False
                self._cond.notify_all()

    def close(self, join_timeout_s: float = 2.0) -> bool:
        """Stop the thread; ``True`` when it ended (a model call stuck in native code is
        abandoned, and the caller must then not release what the work uses)."""
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(join_timeout_s)
        if self._thread.is_alive():
            _log.warning("worker %s did not stop within %.1f s", self._thread.name, join_timeout_s)
            return False
        return True
