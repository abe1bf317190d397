"""What the drives and their bus report to the loop each tick (a value; no bus, no I/O).

Apart from :mod:`supervisor.actuation.drive_bus` so that the loop, which is typed on the
``Drives`` protocol (:mod:`supervisor.runtime.drives`), can name the feedback without importing
the concrete CAN edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from supervisor.actuation.drive_control import DriveSnapshot
from supervisor.vocabulary import Fault, Pose2D


@dataclass(frozen=True, slots=True)
class DriveFeedback:
    """What the drives and the bus told us since the last tick."""

    odometry: Pose2D | None
    faults: frozenset[Fault]
    reset_requested: bool
    fault_reasons: dict[Fault, str] = field(default_factory=dict)
    drives: tuple[DriveSnapshot, ...] = ()
