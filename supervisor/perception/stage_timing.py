"""Timing and failure handling shared by the per-frame stages (the pipeline, the looks, the hand tracks)."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager

from supervisor.errors import ModelError
from supervisor.perception.frames import Frame

_log = logging.getLogger("supervisor.perception.pipeline")


@contextmanager
def failures_as_model_error(frame: Frame) -> Iterator[None]:
    """Any exception of a stage on ``frame`` as a :class:`ModelError` (logged with its traceback)."""
    try:
        yield
    except ModelError:
        raise
    except Exception as exc:  # a bug in a pure stage must stop the robot, not crash the edge
        _log.exception("perception failed on frame %d", frame.index)
        raise ModelError(f"perception failed on frame {frame.index}: {exc!r}") from exc


@contextmanager
def timed(timings: dict[str, float], stage: str) -> Iterator[None]:
    """Add the time spent in the block to ``timings[stage]``."""
    start = time.perf_counter()
    try:
        yield
    finally:
        timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - start
