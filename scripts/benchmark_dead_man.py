#!/usr/bin/env python3
"""How long the drives run on after the supervisor dies, and how long the SDO boot takes per drive.

All real code in one process on python-can's ``virtual`` bus: the control loop on the monotonic
clock in its own thread, two ``hil.drive_sim`` drives (``--profile full``: the consumer heartbeat
the boot configuration writes) stepped by their own 100 Hz thread, as firmware would be. Each
round: configure the drives by SDO (timed per drive), reset, point N until both wheels run at
speed, then the supervisor dies: its loop thread stops dead, no final frame (as after SIGKILL).
Measured from its last NMT heartbeat on the bus to both drives at standstill.

The real-process figure (SIGKILL of ``gesture-supervisor run`` on vcan0, in the VM) is printed by
``tests/vcan/test_drive_boot_on_vcan.py``; this one is the protocol's own time, without the VM.

    .venv/bin/python scripts/benchmark_dead_man.py --rounds 10
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import can  # noqa: E402

from supervisor.actuation.drive_bus import DriveBus  # noqa: E402
from supervisor.actuation.kinematics import BaseGeometry  # noqa: E402
from supervisor.actuation.simulated_drives import simulated_drives  # noqa: E402
from supervisor.files.config_file import load_config  # noqa: E402
from supervisor.runtime.control_loop import ControlLoop  # noqa: E402
from supervisor.vocabulary import (  # noqa: E402
    Direction,
    EvidenceSample,
    Gesture,
    HandEvidence,
    State,
)

POINT = HandEvidence(Gesture.POINTING, 0.95, direction=Direction.N)


class Operator:
    """Evidence: a reset, then pointing N for ever."""

    def __init__(self) -> None:
        self.reset = True

    def poll(self, now: float) -> EvidenceSample:
        reset, self.reset = self.reset, False
        return EvidenceSample(evidence_t=now, hand=None if reset else POINT, reset_requested=reset)

    def close(self) -> None:
        pass


def _die(_now: float) -> None:
    raise SystemExit  # not an Exception: the loop's crash path (quick stop frames) does not run


def one_round(index: int) -> tuple[list[float], float]:
    """(SDO boot seconds per drive, seconds from the last NMT heartbeat to both drives still)."""
    channel = f"deadman-{os.getpid()}-{index}"
    cfg = load_config(None)
    bus = {"interface": "virtual", "channel": channel}
    cfg = cfg.model_copy(update={"can": cfg.can.model_copy(update=bus)})
    sims = simulated_drives(cfg.can)
    watch = can.Bus(interface="virtual", channel=channel)
    drives = DriveBus(cfg.can, can.Bus(interface="virtual", channel=channel))
    report = drives.configure_drives((cfg.control.max_linear_mps, cfg.control.max_angular_radps))
    assert not report.refused, report.refused
    stop_sims = threading.Event()

    def firmware() -> None:
        while not stop_sims.wait(0.01):
            sims.step(time.monotonic())

    threading.Thread(target=firmware, daemon=True).start()
    loop = ControlLoop(cfg, Operator(), drives)  # type: ignore[arg-type]
    runner = threading.Thread(target=lambda: loop.run(install_signal_handlers=False), daemon=True)
    runner.start()
    deadline = time.monotonic() + 30.0
    cruise = BaseGeometry.from_config(cfg.can).wheel_velocities(0.3, 0.0)  # pointing N: 0.3 m/s
    while not all(sim.velocity >= 0.99 * v for sim, v in zip(sims.sims, cruise, strict=True)):
        assert time.monotonic() < deadline, "the drives never reached speed"
        time.sleep(0.01)
    assert loop.last_record is not None and loop.last_record.result.state is State.EXECUTING
    loop.tick = _die  # type: ignore[method-assign]  # the next tick never comes, no last frame either
    runner.join(5.0)
    heartbeat_id = 0x700 + cfg.can.supervisor_node_id
    last = 0.0
    while (msg := watch.recv(timeout=0.0)) is not None:
        if msg.arbitration_id == heartbeat_id:
            last = msg.timestamp
    while not all(s.velocity == 0.0 for s in sims.sims):
        assert time.monotonic() < deadline + 10.0, "the drives never stopped"
        time.sleep(0.001)
    stopped = time.time()
    stop_sims.set()
    drives.close()
    sims.close()
    watch.shutdown()
    return [d.boot_s for d in report.configured], stopped - last


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=10)
    args = parser.parse_args()
    logging.disable(logging.WARNING)  # the loop's start-up faults, once per round
    boots: list[float] = []
    stops: list[float] = []
    for index in range(args.rounds):
        boot, stop = one_round(index)
        boots += boot
        stops.append(stop)
        print(f"round {index}: boot {', '.join(f'{b * 1000:.0f}' for b in boot)} ms; "
              f"last NMT heartbeat -> standstill {stop * 1000:.0f} ms")  # fmt: skip
    cfg = load_config(None)
    q = statistics.quantiles
    print(f"SDO boot per drive: p50 {statistics.median(boots) * 1000:.0f} ms, max {max(boots) * 1000:.0f} ms "
          f"({len(boots)} boots)")  # fmt: skip
    print(f"supervisor dead -> both drives at standstill: p50 {statistics.median(stops) * 1000:.0f} ms, "
          f"p90 {q(stops, n=10)[-1] * 1000:.0f} ms, max {max(stops) * 1000:.0f} ms (consumer heartbeat "
          f"{cfg.can.left_drive.consumer_heartbeat_ms} ms + quick stop ramp at "
          f"{cfg.can.limits.quick_stop_deceleration_mps2} m/s²)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
