"""The newest-frame worker on its own, with a plain Python function as the model (no MediaPipe)."""

from __future__ import annotations

import threading

import numpy as np

from supervisor.perception.frames import Frame
from supervisor.perception.newest_frame_worker import NewestFrameWorker

_IMAGE = np.zeros((4, 4, 3), np.uint8)


def _frame(i: int) -> Frame:
    return Frame(_IMAGE, i / 30.0, i)


def test_each_frame_gets_its_own_result_when_the_caller_waits() -> None:
    worker = NewestFrameWorker("t", lambda f: f.index * 10)
    try:
        for i in range(20):
            done = worker.collect(worker.submit(_frame(i)), 5.0)
            assert done is not None and (done.frame_index, done.value, done.error) == (i, i * 10, None)
        assert worker.stats().done == 20 and worker.stats().skipped == 0
    finally:
        assert worker.close()


def test_a_busy_worker_skips_to_the_newest_frame_and_never_repeats_one() -> None:
    gate = threading.Event()
    worked: list[int] = []

    def slow(frame: Frame) -> int:
        gate.wait(5.0)
        worked.append(frame.index)
        return frame.index

    worker = NewestFrameWorker("t", slow)
    try:
        first = worker.submit(_frame(0))
        assert worker.collect(first, 0.05) is None  # still working: nothing new, no stale repeat
        for i in range(1, 6):  # frames 1..4 are replaced before the worker is free
            worker.submit(_frame(i))
        gate.set()
        newest = worker.collect(5, 5.0)
        assert newest is not None and newest.frame_index == 5
        assert worked == [0, 5]
        assert worker.stats().skipped == 4
        assert worker.collect(5, 0.0) is None  # a result is handed out once
    finally:
        gate.set()
        assert worker.close()


def test_an_exception_is_handed_to_the_caller_with_its_frame() -> None:
    def broken(frame: Frame) -> int:
        raise RuntimeError(f"model failed on {frame.index}")

    worker = NewestFrameWorker("t", broken)
    try:
        done = worker.collect(worker.submit(_frame(3)), 5.0)
        assert done is not None and done.value is None and done.frame_index == 3
        assert isinstance(done.error, RuntimeError) and "on 3" in str(done.error)
    finally:
        assert worker.close()


def test_close_reports_a_worker_stuck_in_its_model() -> None:
    started, stuck = threading.Event(), threading.Event()

    def hang(_: Frame) -> bool:
        started.set()
        return stuck.wait(5.0)

    worker = NewestFrameWorker("t", hang)
    worker.submit(_frame(0))
    assert started.wait(5.0)
    assert worker.close(join_timeout_s=0.1) is False  # the caller must then keep the model open
    stuck.set()
