#!/usr/bin/env python3
"""Soak run: a scripted operator through the real control loop and daemon services for minutes.

What runs (all real code, one process): :class:`~supervisor.runtime.control_loop.ControlLoop` at
the configured rate on the monotonic clock, :class:`~supervisor.actuation.drive_bus.DriveBus` on
python-can's ``virtual`` bus, two ``simulated_drive.DriveSim`` drives stepped by their own thread
(as their own firmware would), and :class:`~supervisor.daemon.services.DaemonServices`
(journal on disk, control socket, metrics endpoint). A client thread asks ``status`` over the
socket and scrapes ``/metrics`` every few seconds, and resets the robot when the script says so.

The script repeats a 12 s operator cycle: reset, point N (navigate), hand lost (stop), open palm
(e-stop), reset, fist (home), a person walking into the warning zone and out again.

Every ``--sample-s`` it records RSS, thread count and open file descriptors of this process and
prints a table at the end; exit code 1 if any grew beyond noise after the first sample: RSS by
more than ``--rss-tolerance-mib`` at the last sample; threads or fds by more than 0 in *every*
sample of the second half (a leak stays; a worker thread or a connection that happens to be
alive at one sample on a loaded machine does not, and is not a leak). The servers' reply workers
are not counted: their pools start them on demand, up to the pool's bound, and keep them (two
requests that overlap once on a loaded machine start a second worker for good).

    .venv/bin/python scripts/soak.py --minutes 10            # the figures in the closing note
    .venv/bin/python scripts/soak.py --minutes 0.4 --sample-s 4   # the test suite's short run
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import can  # noqa: E402

from supervisor.actuation.drive_bus import DriveBus  # noqa: E402
from supervisor.actuation.simulated_drive import DriveSim, DriveSimOptions  # noqa: E402
from supervisor.daemon.control_socket import request  # noqa: E402
from supervisor.daemon.services import DaemonServices  # noqa: E402
from supervisor.files.config_file import load_config  # noqa: E402
from supervisor.runtime.control_loop import ControlLoop  # noqa: E402
from supervisor.runtime.sources import TimedSample, TimelineSource  # noqa: E402
from supervisor.vocabulary import (  # noqa: E402
    Direction,
    EvidenceSample,
    Gesture,
    HandEvidence,
    PersonEvidence,
)

CYCLE_S = 12.0
EVIDENCE_HZ = 20.0
POINT = HandEvidence(Gesture.POINTING, 0.95, direction=Direction.N)
PALM = HandEvidence(Gesture.OPEN_PALM, 0.95)
FIST = HandEvidence(Gesture.FIST, 0.95)


@dataclass(frozen=True)
class Sample:
    t_s: float
    rss_kib: int
    threads: int
    fds: int
    ticks: int
    journal_lines: int


def _proc_status() -> dict[str, str]:
    out = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        key, _, value = line.partition(":")
        out[key] = value.strip()
    return out


def _settled_fd_count(timeout_s: float = 2.0) -> int:
    """Open fds once no connection is closing any more: the same count twice, 0.1 s apart
    (the daemon's side of a request that just finished may be closed a moment later)."""
    deadline = time.monotonic() + timeout_s
    count = len(os.listdir("/proc/self/fd"))
    while time.monotonic() < deadline:
        time.sleep(0.1)
        again = len(os.listdir("/proc/self/fd"))
        if again == count:
            break
        count = again
    return count


def _pool_workers() -> int:
    """Reply workers of the bounded servers' pools (``<server>-reply_N``, ``<server>-owner_N``)."""
    return sum(1 for t in threading.enumerate() if "-reply_" in t.name or "-owner_" in t.name)


def take_sample(start: float, loop: ControlLoop, services: DaemonServices) -> Sample:
    """One sample; call it while no operator request is in flight (see ``Operator.quiet``)."""
    fds = _settled_fd_count()
    status = _proc_status()
    health = services.journal.health() if services.journal is not None else None
    return Sample(
        t_s=time.monotonic() - start,
        rss_kib=int(status["VmRSS"].split()[0]),
        threads=int(status["Threads"]) - _pool_workers(),
        fds=fds,
        ticks=loop.ticks,
        journal_lines=health.written if health else 0,
    )


def settled_growth(values: list[int]) -> int:
    """Growth that stayed: the least value of the second half of the samples minus the first."""
    return min(values[len(values) // 2 :]) - values[0]


def operator_at(phase: float) -> tuple[HandEvidence | None, tuple[PersonEvidence, ...], bool]:
    """(hand, persons, reset) of the scripted operator at ``phase`` seconds into a cycle."""
    hand: HandEvidence | None = None
    persons: tuple[PersonEvidence, ...] = ()
    if 0.5 <= phase < 3.5:
        hand = POINT
    elif 4.0 <= phase < 4.6:
        hand = PALM
    elif 6.5 <= phase < 9.0:
        hand = FIST
    if 9.5 <= phase < 11.5:  # someone walks from 4 m to 1.8 m and back
        distance = 4.0 - 2.2 * (1.0 - abs(phase - 10.5))
        persons = (PersonEvidence(distance, 0.1, track_id=1),)
    return hand, persons, False


def scripted_source(duration_s: float) -> TimelineSource:
    frames = []
    n = int(duration_s * EVIDENCE_HZ)
    for i in range(n):
        t = i / EVIDENCE_HZ
        hand, persons, _ = operator_at(t % CYCLE_S)
        frames.append(TimedSample(t, EvidenceSample(evidence_t=t, hand=hand, persons=persons)))
    return TimelineSource(frames, duration_s)


class Drives(threading.Thread):
    """Both simulated drives on their own 100 Hz thread, like firmware on their own MCU."""

    def __init__(self, channel: str, nodes: tuple[int, int], heartbeat_id: int) -> None:
        super().__init__(name="drive-sims", daemon=True)
        self.buses = [can.Bus(interface="virtual", channel=channel) for _ in nodes]
        self.sims = [
            DriveSim(bus, DriveSimOptions(node_id=node))
            for bus, node in zip(self.buses, nodes, strict=True)
        ]
        self.stop_event = threading.Event()

    def run(self) -> None:
        while not self.stop_event.wait(0.01):
            now = time.monotonic()
            for sim in self.sims:
                sim.step(now)

    def close(self) -> None:
        self.stop_event.set()
        self.join(2.0)
        for bus in self.buses:
            bus.shutdown()


class Operator(threading.Thread):
    """Status over the socket, a metrics scrape, and a reset at the start of every half-cycle."""

    def __init__(self, services: DaemonServices, start: float) -> None:
        super().__init__(name="operator", daemon=True)
        self.services = services
        self.start_t = start
        self.stop_event = threading.Event()
        self.requests = 0
        self.errors: list[str] = []
        # held while a request is in flight: a sample taken under it does not count that
        # request's sockets as a leak (a sampled fd count once failed the short soak that way)
        self.quiet = threading.Lock()

    def run(self) -> None:
        last_cycle_reset = -1.0
        while not self.stop_event.wait(0.25):
            phase = (time.monotonic() - self.start_t) % CYCLE_S
            slot = (time.monotonic() - self.start_t) // (CYCLE_S / 2)
            with self.quiet:
                self._requests(phase, slot != last_cycle_reset)
            if phase % (CYCLE_S / 2) < 0.5:
                last_cycle_reset = slot

    def _requests(self, phase: float, new_half_cycle: bool) -> None:
        try:
            if phase % (CYCLE_S / 2) < 0.5 and new_half_cycle:
                request(self.services.socket.path, {"cmd": "reset"})
                self.requests += 1
            if int(phase * 4) % 12 == 0:
                request(self.services.socket.path, {"cmd": "status"})
                endpoint = self.services.status().get("metrics")
                if isinstance(endpoint, str):
                    urllib.request.urlopen(endpoint, timeout=2).read()
                self.requests += 1
        except Exception as exc:  # record, keep soaking
            self.errors.append(str(exc))

    def close(self) -> None:
        self.stop_event.set()
        self.join(5.0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--sample-s", type=float, default=60.0)
    parser.add_argument("--rss-tolerance-mib", type=float, default=8.0)
    parser.add_argument("--json", action="store_true", help="also print the samples as one JSON line")
    args = parser.parse_args(argv)
    duration = args.minutes * 60.0

    work = Path(tempfile.mkdtemp(prefix="gs-soak-"))
    base = load_config()
    channel = f"soak-{os.getpid()}"
    config = base.model_copy(update={
        "can": base.can.model_copy(update={"interface": "virtual", "channel": channel}),
        "daemon": base.daemon.model_copy(update={
            "socket": base.daemon.socket.model_copy(update={"path": str(work / "control.sock")}),
            "metrics": base.daemon.metrics.model_copy(update={"port": 0}),
            "journal": base.daemon.journal.model_copy(
                update={"dir": str(work / "journal"), "max_bytes": 1 << 20}),
        }),
    })  # fmt: skip

    drives = Drives(
        channel, (config.can.left_node_id, config.can.right_node_id), config.can.heartbeat_frame_id
    )
    drive_bus = DriveBus.open(config.can)
    services = DaemonServices(config, None, source="soak script")
    services.start()
    loop = ControlLoop(config, scripted_source(duration + 5.0), drive_bus, observers=[services])
    services.attach(loop)
    loop.stop_when_source_finished = False
    drives.start()

    start = time.monotonic()
    operator = Operator(services, start)
    operator.start()
    samples: list[Sample] = []
    code: list[int] = []
    runner = threading.Thread(target=lambda: code.append(loop.run(install_signal_handlers=False)))
    runner.start()
    try:
        time.sleep(min(5.0, args.sample_s))  # warm-up: imports, first allocations, caches
        with operator.quiet:
            samples.append(take_sample(start, loop, services))
        while time.monotonic() - start < duration:
            time.sleep(max(0.0, min(args.sample_s, duration - (time.monotonic() - start))))
            with operator.quiet:
                samples.append(take_sample(start, loop, services))
    finally:
        operator.close()
        loop.request_stop("soak finished")
        runner.join(10.0)
        status = services.status()
        services.stop(loop, code[0] if code else 1)
        loop.close()
        drives.close()

    print(f"soak: {duration / 60:.1f} min, {loop.ticks} ticks, {loop.overruns} overruns, "
          f"{operator.requests} socket/metrics requests, {len(operator.errors)} client errors, "
          f"journal {status.get('journal')}")  # fmt: skip
    print(f"{'t_s':>7} {'rss_MiB':>8} {'threads':>7} {'fds':>4} {'ticks':>7} {'journal':>8}")
    for s in samples:
        print(
            f"{s.t_s:7.0f} {s.rss_kib / 1024:8.1f} {s.threads:7d} {s.fds:4d} {s.ticks:7d} "
            f"{s.journal_lines:8d}"
        )
    if args.json:
        print("samples:", json.dumps([s.__dict__ for s in samples]))
    first, last = samples[0], samples[-1]
    growth = {
        "rss_mib": (last.rss_kib - first.rss_kib) / 1024,
        "threads": settled_growth([s.threads for s in samples]),
        "fds": settled_growth([s.fds for s in samples]),
    }
    print(f"growth after warm-up: rss {growth['rss_mib']:+.1f} MiB, threads {growth['threads']:+d}, "
          f"fds {growth['fds']:+d}")  # fmt: skip
    if operator.errors:
        print("client errors (first 3):", operator.errors[:3])
    ok = growth["rss_mib"] <= args.rss_tolerance_mib and growth["threads"] <= 0 and growth["fds"] <= 0
    return 0 if ok and code == [0] else 1


if __name__ == "__main__":
    sys.exit(main())
