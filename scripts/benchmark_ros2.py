#!/usr/bin/env python3
"""The control tick's duration with the ROS 2 publisher on vs off (issue 13: p99 within 0.2 ms).

The real loop in real time at ``control.rate_hz`` (the demo's set-up: core, CANopen edge, two
simulated drives on python-can's virtual bus, the built-in scenario), once without and once with
the Ros2Bridge publishing on loopback; rounds alternate (off, on, off, on, ...) so that load from
other jobs on this shared machine falls on both. A Fast DDS subscriber (build/fastdds-probe, when
built) reads every topic, so the writes really go out. The figure is each tick's whole
``ControlLoop.tick`` (read, poll, core, write, every observer), by ``time.perf_counter``.

    .venv/bin/python scripts/benchmark_ros2.py [--rounds 2] [--seconds 20]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import can

from supervisor.actuation.drive_bus import DriveBus
from supervisor.actuation.simulated_drives import simulated_drives
from supervisor.actuation.supervisor_frames import load_codec
from supervisor.cli.demo import DEFAULT_SCENARIO
from supervisor.cli.run import with_can_overrides
from supervisor.config.ros2 import Ros2Config
from supervisor.files.config_file import load_config
from supervisor.runtime.control_loop import ControlLoop, TickRecord
from supervisor.runtime.ros2_bridge import Ros2Bridge
from supervisor.runtime.sources import ScenarioSource

REPO = Path(__file__).resolve().parents[1]
PROBE = REPO / "build" / "fastdds-probe"


def one_round(publisher: bool, seconds: float, domain: int, channel: str) -> list[float]:
    source = ScenarioSource.from_file(DEFAULT_SCENARIO)
    scenario = source.scenario
    cfg = load_config(None, overrides=scenario.config, overrides_origins=scenario.config_origins)
    cfg = with_can_overrides(cfg, interface="virtual", channel=channel)
    ros2 = Ros2Config(enabled=True, domain_id=domain, namespace="/bench", interface="lo",
                      multicast=False, peers=("127.0.0.1",))  # fmt: skip
    cfg = cfg.model_copy(update={"ros2": ros2})
    codec = load_codec(cfg.can)
    sims = simulated_drives(cfg.can)
    drives = DriveBus(cfg.can, can.Bus(interface="virtual", channel=channel), codec)
    drives.configure_drives((cfg.control.max_linear_mps, cfg.control.max_angular_radps))
    loop = ControlLoop(cfg, source, drives, observers=[sims], stop_when_source_finished=False)
    bridge = None
    if publisher:
        bridge = Ros2Bridge(cfg)
        bridge.attach(loop)
        if not bridge.start():
            sys.exit("DDS did not start")
        bridge.wait_for_subscriber(5.0)
    durations: list[float] = []
    original = loop.tick

    def timed_tick(now: float) -> TickRecord:
        t0 = time.perf_counter()
        record = original(now)
        durations.append(time.perf_counter() - t0)
        return record

    loop.tick = timed_tick  # type: ignore[method-assign]
    try:
        loop.run(max_ticks=round(seconds * cfg.control.rate_hz), install_signal_handlers=False)
    finally:
        if bridge is not None:
            bridge.stop()
            print(f"  publisher: {bridge.stats()}")
        loop.close()
        sims.close()
    return durations[5:]  # the first ticks pay for imports and first allocations


def percentile(values: list[float], q: float) -> float:
    return statistics.quantiles(values, n=1000, method="inclusive")[round(q * 10) - 1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    domain = 150 + os.getpid() % 50
    probe = None
    if PROBE.exists():
        probe = subprocess.Popen([str(PROBE), "--domain", str(domain), "--namespace", "/bench",
                                  "--seconds", str(args.rounds * args.seconds * 2 + 60)],
                                 stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)  # fmt: skip
    else:
        print(f"(no {PROBE}: hil/fastdds/build makes it; publishing without a subscriber)")
    ticks: dict[bool, list[float]] = {False: [], True: []}
    try:
        for r in range(args.rounds):
            for publisher in (False, True):
                print(f"round {r + 1}: publisher {'on' if publisher else 'off'} ({args.seconds:.0f} s)")
                ticks[publisher] += one_round(publisher, args.seconds, domain, f"bench-{os.getpid()}-{r}")
    finally:
        if probe is not None:
            probe.terminate()
            probe.wait(10)
    print(f"{'publisher':>10} {'ticks':>6} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8}")
    for publisher, values in ticks.items():
        print(f"{'on' if publisher else 'off':>10} {len(values):6d} {percentile(values, 50) * 1e3:8.3f} "
              f"{percentile(values, 99) * 1e3:8.3f} {max(values) * 1e3:8.3f}")  # fmt: skip
    delta = (percentile(ticks[True], 99) - percentile(ticks[False], 99)) * 1e3
    print(f"p99 on - off: {delta:+.3f} ms (target: within 0.2 ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
