"""What one drive will really do when it has to stop: the envelope's view of a drive (pure).

Built at the edge (:mod:`supervisor.actuation.drive_capabilities`) from the config and the
drive's EDS, never assumed: a deceleration the drive does not apply is not in here.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class DriveModel:
    """One wheel drive's stopping behaviour.

    Attributes:
        side: ``left`` or ``right`` (the YAML key is ``can.<side>_drive``).
        node_id: its CANopen node id.
        dead_man_key: the ``can.<side>_drive`` key that sets the dead-man period
            (``consumer_heartbeat_ms`` or ``rpdo_deadline_ms``), ``None`` when it has none.
        dead_man_s: how long the drive runs on after the supervisor's last frame before it
            stops by itself; ``None``: it never does (only an external stop chain stops it).
        external_stop_chain: declared in the config (``external_stop_chain: true``).
        quick_stop_mps2: the deceleration its quick stop really applies, at the wheel.
        quick_stop_source: the object and the value it comes from (for the table).
        controlled_stop_mps2: the deceleration of a controlled stop (profile deceleration).
    """

    side: str
    node_id: int
    dead_man_key: str | None
    dead_man_s: float | None
    external_stop_chain: bool
    quick_stop_mps2: float
    quick_stop_source: str
    controlled_stop_mps2: float

    @property
    def key(self) -> tuple[str, ...]:
        return ("can", f"{self.side}_drive")
