"""The two simulated wheel drives in this process (``demo``; ``run --simulated-drives``).

One factory, :func:`simulated_drives`: a :class:`~hil.drive_sim.DriveSim` per drive of the config
(its node id, its EDS), on the config's bus (python-can ``virtual`` in-process). Each answers SDO
at once from canopen's notifier on a bus of its own, so the supervisor's boot configuration
(``DriveBus.configure_drives``) runs against them exactly as against real drives before the loop
steps them; as a loop observer the set then steps each drive on the loop's clock after every
tick's frames.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import can

from hil.drive_sim import DriveSim, DriveSimOptions, Profile
from supervisor.config.can import CanConfig

if TYPE_CHECKING:
    from supervisor.runtime.control_loop import TickRecord


class SimulatedDrives:
    """Both drives; a loop observer (see the module docstring)."""

    def __init__(self, sims: list[DriveSim]) -> None:
        self.sims = sims

    def on_tick(self, record: TickRecord) -> None:
        self.step(record.now)

    def step(self, now: float) -> None:
        for sim in self.sims:
            sim.step(now)

    def close(self) -> None:
        for sim in self.sims:
            sim.close()


def sdo_bus(cfg: CanConfig, node_id: int) -> can.BusABC:
    """A bus that sees only the SDO requests to ``node_id`` (for the drive's canopen notifier)."""
    only_sdo = [{"can_id": 0x600 + node_id, "can_mask": 0x7FF, "extended": False}]
    return can.Bus(interface=cfg.interface, channel=cfg.channel, can_filters=only_sdo)


def simulated_drives(cfg: CanConfig, *, profile: Profile = Profile.FULL) -> SimulatedDrives:
    """The drives of ``cfg`` as simulators on ``cfg.interface`` / ``cfg.channel``."""
    sims = [
        DriveSim(
            can.Bus(interface=cfg.interface, channel=cfg.channel),
            DriveSimOptions(node_id=node_id, profile=profile, eds=setup.eds),
            sdo_bus=sdo_bus(cfg, node_id),
        )
        for node_id, setup in ((cfg.left_node_id, cfg.left_drive), (cfg.right_node_id, cfg.right_drive))
    ]
    return SimulatedDrives(sims)
