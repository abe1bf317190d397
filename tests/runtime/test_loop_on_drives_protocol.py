"""The loop runs on anything with the ``Drives`` methods: no CAN bus, no wire codes.

A recording twin stands in for the CANopen ``DriveBus`` (python-can's back-to-back idea one level
up: the seam is the protocol, and the product's bus is one implementation of it). The CAN side of
the same behaviour (frames, EStop cause codes) is ``test_loop_frames.py``.
"""

from __future__ import annotations

from collections.abc import Mapping

from supervisor.actuation.feedback import DriveFeedback
from supervisor.files.config_file import load_config
from supervisor.runtime.control_loop import ControlLoop, FakeClock
from supervisor.runtime.drives import Drives, StopCause
from supervisor.vocabulary import Pose2D, State, StepResult

from .harness import StaticSource


class RecordingDrives:
    """Healthy drives at the origin that remember every call."""

    def __init__(self) -> None:
        self.periods: list[float] = []
        self.written: list[StepResult] = []
        self.stops: list[tuple[StopCause, float]] = []
        self.closed = 0

    @property
    def counters(self) -> Mapping[str, int]:
        return {"tx": len(self.written)}

    def set_tick_period(self, period_s: float) -> None:
        self.periods.append(period_s)

    def read(self, now: float) -> DriveFeedback:
        return DriveFeedback(odometry=Pose2D(), faults=frozenset(), reset_requested=False)

    def write(self, result: StepResult, now: float) -> None:
        self.written.append(result)

    def emergency_stop(self, cause: StopCause, now: float) -> None:
        self.stops.append((cause, now))

    def close(self) -> None:
        self.closed += 1


def _loop(source: StaticSource) -> tuple[ControlLoop, RecordingDrives]:
    drives = RecordingDrives()
    typed: Drives = drives  # `mypy tests/runtime/test_loop_on_drives_protocol.py` checks the twin fits
    cfg = load_config(None)
    return ControlLoop(cfg, source, typed, clock=FakeClock()), drives


def test_a_clean_stop_ends_with_one_shutdown_stop() -> None:
    source = StaticSource()
    source.reset_next = True
    loop, drives = _loop(source)
    assert loop.run(max_ticks=5, install_signal_handlers=False) == 0
    loop.close()
    assert drives.periods == [loop.period_s]
    assert [r.state for r in drives.written] == [State.IDLE] * 5  # reset on the first tick
    assert [cause for cause, _ in drives.stops] == [StopCause.SHUTDOWN]
    assert drives.closed == 1


def test_an_exception_in_a_tick_ends_with_an_internal_error_stop() -> None:
    source = StaticSource()
    source.raise_on_poll = RuntimeError("boom")
    loop, drives = _loop(source)
    assert loop.run(max_ticks=5, install_signal_handlers=False) == 1
    assert loop.exit_reason == "internal_error"
    assert [cause for cause, _ in drives.stops] == [StopCause.INTERNAL_ERROR]
