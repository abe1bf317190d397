"""The seam between the loop and the drives: what :class:`~supervisor.runtime.control_loop.ControlLoop`
needs of them, and why it stops them.

The loop is typed on :class:`Drives`, not on the CAN edge: python-can's lesson (one narrow
``BusABC`` above which nothing names a backend) applied one level up. The CANopen
:class:`~supervisor.actuation.drive_bus.DriveBus` (on socketcan, or python-can's ``virtual`` bus
with the simulated drives) is the one implementation the product ships; a test may hand the loop
anything else with these methods. The wire codes of a stop (the DBC's ``Cause`` table) stay in
the edge: the loop says why it stops in its own terms, :class:`StopCause`.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import Protocol

from supervisor.actuation.feedback import DriveFeedback
from supervisor.vocabulary import StepResult


class StopCause(StrEnum):
    """Why the loop stops the drives for good (the journal's and the EStop frame's cause)."""

    SHUTDOWN = "shutdown"  # a requested stop: a signal, the source finished, a failed service
    INTERNAL_ERROR = "internal_error"  # an exception inside a tick


class Drives(Protocol):
    """What the loop needs of the drives and their bus. Tick-path unless said otherwise.

    None of the tick-path methods may raise for a bus or drive failure: they report it as a
    fault in the next :meth:`read` (the loop treats any exception as an internal error).
    """

    @property
    def counters(self) -> Mapping[str, int]:
        """Frames and errors counted so far (``status``, metrics, ROS 2 diagnostics show them)."""
        ...

    def set_tick_period(self, period_s: float) -> None:
        """The loop's period (at start and after a reload), for the periodic frames."""
        ...

    def read(self, now: float) -> DriveFeedback:
        """What arrived since the last tick: odometry, drive and bus faults, a reset request."""
        ...

    def write(self, result: StepResult, now: float) -> None:
        """This tick's decision to the drives (commands, e-stop, heartbeats)."""
        ...

    def emergency_stop(self, cause: StopCause, now: float) -> None:
        """Best-effort quick stop of every drive as the loop ends (a failure is logged, not retried)."""
        ...

    def close(self) -> None:
        """Release the bus (setup-path; idempotent)."""
        ...
