"""A whole daemon on one CAN bus in this process: loop + core + DriveBus + two DriveSims + a recorder.

Everything is real (python-can buses, the core, the CANopen edge, the simulated drives); only the
clock is fake so that tests count ticks, not seconds. The bus is python-can's ``virtual`` bus by
default; ``GESTURE_SUPERVISOR_TEST_CAN=socketcan:vcan0`` runs the same tests on a kernel vcan.
"""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import can

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.drive_bus import DriveBus
from supervisor.actuation.simulated_drive import DriveSim, DriveSimOptions
from supervisor.actuation.simulated_drives import sdo_bus
from supervisor.actuation.supervisor_frames import SupervisorFrameCodec, load_codec
from supervisor.config.schema import SupervisorConfig
from supervisor.files.config_file import load_config
from supervisor.files.scenario import load_scenario
from supervisor.runtime.control_loop import ControlLoop, FakeClock, TickRecord
from supervisor.runtime.evidence import EvidenceSource
from supervisor.runtime.sources import ScenarioSource
from supervisor.vocabulary import EvidenceSample

_channels = itertools.count()


def can_target() -> tuple[str, str]:
    """(interface, channel) for tests: ``GESTURE_SUPERVISOR_TEST_CAN=interface:channel`` or virtual."""
    spec = os.environ.get("GESTURE_SUPERVISOR_TEST_CAN")
    if spec:
        interface, _, channel = spec.partition(":")
        return interface, channel or "vcan0"
    return "virtual", f"test-{os.getpid()}-{next(_channels)}"


def make_config(interface: str, channel: str, overrides: dict[str, object] | None = None) -> SupervisorConfig:
    cfg = load_config(None, overrides=overrides or {})
    can_cfg = cfg.can.model_copy(update={"interface": interface, "channel": channel})
    return cfg.model_copy(update={"can": can_cfg})


@dataclass
class Recorded:
    """One frame seen by the recorder, with the tick it was recorded after."""

    tick: int
    arbitration_id: int
    data: bytes


@dataclass
class Harness:
    """See the module docstring. Build with :func:`build_harness`; always ``close()``."""

    cfg: SupervisorConfig
    loop: ControlLoop
    sims: list[DriveSim]
    recorder: can.BusABC
    codec: SupervisorFrameCodec
    panel: can.BusABC
    frames: list[Recorded] = field(default_factory=list)
    tx: list[Recorded] = field(default_factory=list)  # what the daemon itself sent (its bus tap)
    records: list[TickRecord] = field(default_factory=list)
    step_sims: bool = True
    settle_s: float = 0.0
    before_sims: list[Callable[[TickRecord], None]] = field(default_factory=list)
    _buses: list[can.BusABC] = field(default_factory=list)

    @property
    def clock(self) -> FakeClock:
        assert isinstance(self.loop.clock, FakeClock)
        return self.loop.clock

    def on_tick(self, record: TickRecord) -> None:
        if self.settle_s:
            time.sleep(self.settle_s)  # a kernel bus delivers through a softirq, not inside send()
        self.records.append(record)
        for hook in self.before_sims:
            hook(record)
        self._drain(record.index)
        if self.step_sims:
            for sim in self.sims:
                sim.step(record.now)

    def on_message_received(self, msg: can.Message) -> None:
        if not msg.is_rx:
            self.tx.append(Recorded(self.loop.ticks, msg.arbitration_id, bytes(msg.data)))

    def _drain(self, tick: int) -> None:
        while (msg := self.recorder.recv(timeout=0.0)) is not None:
            self.frames.append(Recorded(tick, msg.arbitration_id, bytes(msg.data)))

    def run_ticks(self, n: int) -> list[TickRecord]:
        """Step the loop ``n`` ticks on the fake clock."""
        out = []
        for _ in range(n):
            now = self.clock.t
            out.append(self.loop.tick(now))
            self.clock.t = now + self.loop.period_s
        return out

    def run_until(self, pred: Callable[[TickRecord], bool], max_ticks: int = 2000) -> TickRecord:
        for _ in range(max_ticks):
            (rec,) = self.run_ticks(1)
            if pred(rec):
                return rec
        raise AssertionError(
            f"condition not reached within {max_ticks} ticks (last state {rec.result.state})"
        )

    def send_panel(self, frame: co.Frame) -> None:
        self.panel.send(
            can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False)
        )

    def rpdos(self, node_id: int, *, own: bool = False) -> list[tuple[int, co.Rpdo1]]:
        """RPDO1s to ``node_id`` seen by the recorder (``own``: only those the daemon sent)."""
        cob = co.pdo_cob_id(co.Pdo.RPDO1, node_id)
        out = []
        for f in self.tx if own else self.frames:
            if f.arbitration_id == cob and (pdo := co.decode_rpdo1(f.data)) is not None:
                out.append((f.tick, pdo))
        return out

    def ticks_of(self, arbitration_id: int) -> list[int]:
        return [f.tick for f in self.frames if f.arbitration_id == arbitration_id]

    def close(self) -> None:
        self.loop.drives.close()
        for sim in self.sims:
            sim.close()
        for bus in self._buses:
            bus.shutdown()


class StaticSource:
    """An evidence source whose sample the test sets directly (fresh at every poll)."""

    def __init__(self) -> None:
        self.hand = None
        self.reset_next = False
        self.raise_on_poll: Exception | None = None

    def poll(self, now: float) -> EvidenceSample:
        if self.raise_on_poll is not None:
            raise self.raise_on_poll
        reset, self.reset_next = self.reset_next, False
        return EvidenceSample(evidence_t=now, hand=self.hand, reset_requested=reset)

    def close(self) -> None:
        pass


def build_harness(
    source: EvidenceSource | None = None,
    *,
    scenario: Path | None = None,
    overrides: dict[str, object] | None = None,
    sim_options: dict[str, object] | None = None,
    wrap_bus: Callable[[can.BusABC], can.BusABC] | None = None,
    boot: bool = False,
) -> Harness:
    """The whole daemon in this process; ``boot``: configure the drives by SDO first, as ``run`` does
    (without it they keep their EDS defaults: the loop's PDO mapping, no dead-man)."""
    interface, channel = can_target()
    if scenario is not None:
        sc = load_scenario(scenario)
        source = ScenarioSource(sc)
        overrides = {**sc.config, **(overrides or {})}
    assert source is not None
    cfg = make_config(interface, channel, overrides)
    codec = load_codec(cfg.can)
    buses: list[can.BusABC] = []

    def new_bus() -> can.BusABC:
        bus = can.Bus(interface=interface, channel=channel)
        buses.append(bus)
        return bus

    recorder = new_bus()  # first, so that it sees everything sent after it
    panel = new_bus()
    sims = [
        DriveSim(
            new_bus(),
            DriveSimOptions(node_id=n, **(sim_options or {})),  # type: ignore[arg-type]
            # with boot: canopen's notifier answers SDO while nobody steps the drives yet
            sdo_bus=sdo_bus(cfg.can, n) if boot else None,
        )
        for n in (cfg.can.left_node_id, cfg.can.right_node_id)
    ]
    daemon_bus = can.Bus(interface=interface, channel=channel)
    drives = DriveBus(cfg.can, wrap_bus(daemon_bus) if wrap_bus else daemon_bus, codec)
    if boot:
        report = drives.configure_drives((cfg.control.max_linear_mps, cfg.control.max_angular_radps))
        assert not report.refused, report.refused
    loop = ControlLoop(cfg, source, drives, clock=FakeClock(100.0))
    harness = Harness(cfg, loop, sims, recorder, codec, panel, _buses=buses)
    harness.settle_s = 0.0 if interface == "virtual" else 0.002
    loop.observers.append(harness)
    drives.taps.append(harness)
    return harness


def runs(values: list[int]) -> list[int]:
    """Collapse consecutive repeats: [0, 0, 6, 7, 7] -> [0, 6, 7]."""
    return [v for v, _ in itertools.groupby(values)]
