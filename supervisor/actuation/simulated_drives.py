"""The two simulated wheel drives in this process (``demo``, ``run --simulated-drives``, ``bench``).

One factory, :func:`simulated_drives`: a :class:`~.simulated_drive.DriveSim` per drive of the config
(its node id, its EDS), on the config's bus (python-can ``virtual`` in-process). Each answers SDO
at once from canopen's notifier on a bus of its own, so the supervisor's boot configuration
(``DriveBus.configure_drives``) runs against them exactly as against real drives before the loop
steps them. Then they step on the loop's own clock (simulated or wall): either as a loop observer
(after every tick's frames) or, in ``demo`` and ``run --simulated-drives``, through
:meth:`SimulatedDrives.clock`, right before each tick reads the bus. That way a loop that stalls
(a loaded laptop) stalls its drives with it instead of reading a heartbeat that aged while nobody
stepped them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import can

from supervisor.actuation.eds import eds_path
from supervisor.actuation.simulated_drive import DriveSim, DriveSimOptions, Profile
from supervisor.config.can import CanConfig

if TYPE_CHECKING:
    import threading


class Clock(Protocol):
    """The control loop's clock (``supervisor.runtime.control_loop.Clock``; actuation sits below
    the runtime, so it is restated here)."""

    def now(self) -> float: ...

    def sleep_until(self, deadline: float, stop: threading.Event) -> None: ...


class TickRecord(Protocol):
    """What a loop observer is given each tick (only its time matters here)."""

    @property
    def now(self) -> float: ...


class SimulatedDrives:
    """Both drives; a loop observer (see the module docstring)."""

    def __init__(self, sims: list[DriveSim]) -> None:
        self.sims = sims

    def on_tick(self, record: TickRecord) -> None:
        self.step(record.now)

    def step(self, now: float) -> None:
        for sim in self.sims:
            sim.step(now)

    def clock(self, inner: Clock) -> Clock:
        """The loop's clock, stepping the drives each time the loop wakes for its next tick (use it
        instead of adding the set as an observer, not as well)."""
        return _SteppingClock(inner, self)

    def close(self) -> None:
        for sim in self.sims:
            sim.close()


class _SteppingClock:
    def __init__(self, inner: Clock, drives: SimulatedDrives) -> None:
        self._inner = inner
        self._drives = drives

    def now(self) -> float:
        return self._inner.now()

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        self._inner.sleep_until(deadline, stop)
        self._drives.step(self._inner.now())


def sdo_bus(cfg: CanConfig, node_id: int) -> can.BusABC:
    """A bus that sees only the SDO requests to ``node_id`` (for the drive's canopen notifier)."""
    only_sdo = [{"can_id": 0x600 + node_id, "can_mask": 0x7FF, "extended": False}]
    return can.Bus(interface=cfg.interface, channel=cfg.channel, can_filters=only_sdo)


def simulated_drives(cfg: CanConfig, *, profile: Profile = Profile.FULL) -> SimulatedDrives:
    """The drives of ``cfg`` as simulators on ``cfg.interface`` / ``cfg.channel``."""
    sims = [
        DriveSim(
            can.Bus(interface=cfg.interface, channel=cfg.channel),
            DriveSimOptions(node_id=node_id, profile=profile, eds=eds_path(setup)),
            sdo_bus=sdo_bus(cfg, node_id),
        )
        for node_id, setup in ((cfg.left_node_id, cfg.left_drive), (cfg.right_node_id, cfg.right_drive))
    ]
    return SimulatedDrives(sims)
