"""Interop with an independent DDS: eProsima Fast DDS (ROS 2's default middleware) against the daemon.

The daemon (``gesture-supervisor demo --ros2``: the real loop, core and CANopen edge with two
simulated drives, on the built-in scenario, in real time) publishes with Cyclone DDS; the probe
(hil/fastdds/probe.cpp, built here against Debian's libfastrtps-dev) has the ROS 2 types written
by hand from the .msg files. Checked on the wire:

* gesture_commands arrive in the scenario's order, as std_msgs/String;
* a remote e-stop (std_msgs/Bool true on <ns>/estop) sent while the robot homes is latched by
  the daemon within one tick, and shows in state and gesture_commands;
* a subscriber that joins after the last state change still gets the current state (transient
  local);
* ``run`` (the daemon with its journal) publishes state and diagnostics, and journals a remote
  e-stop as a fault with cause remote_estop.

Loopback only: both sides use only 127.0.0.1 (Cyclone: interface lo, multicast off, peer
127.0.0.1; Fast DDS: UDPv4 on 127.0.0.1 only, no multicast, no shared memory), a domain id and
namespace of this test run. Skips, saying why, only where Fast DDS or the [ros2] extra is missing
and cannot be installed (never in CI: there it fails).
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import pytest

REPO = Path(__file__).resolve().parents[2]
EXPECTED_COMMANDS = ["reset", "navigate N", "navigate NW", "estop", "reset", "home", "estop"]
LATCH_LINE = re.compile(r"ros2 < remote e-stop latched by tick (\d+) \((\d+) tick\(s\) in between")
ECHO_LINE = re.compile(r"ros2 > \S+/gesture_commands '(.*)'$")

pytestmark = pytest.mark.slow


def _unavailable(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI must install it: scripts/test runs hil/fastdds/install-packages)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def probe(tmp_path_factory: pytest.TempPathFactory) -> Path:
    try:
        import cyclonedds  # noqa: F401
    except ImportError:
        _unavailable("the [ros2] extra (cyclonedds) is not installed: pip install -e '.[ros2]'")
    out = tmp_path_factory.mktemp("fastdds") / "fastdds-probe"
    build = subprocess.run([str(REPO / "hil/fastdds/build"), str(out)], capture_output=True, text=True,
                           check=False, timeout=600)  # fmt: skip
    if build.returncode == 3:
        _unavailable(build.stderr.strip())
    assert build.returncode == 0, build.stderr[-3000:]
    return out


class Lines:
    """A process's stdout, line by line, read on a thread (never blocks the test past a timeout)."""

    def __init__(self, stream: IO[str]) -> None:
        self.seen: list[str] = []
        self._queue: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream: IO[str]) -> None:
        for line in stream:
            self._queue.put(line.rstrip("\n"))
        self._queue.put(None)

    def wait_for(self, pred: Callable[[str], bool], timeout_s: float, what: str) -> str:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                line = self._queue.get(timeout=max(0.01, left))
            except queue.Empty:
                line = None if left <= 0 else ""
            if line is None:
                last = "\n".join(self.seen[-30:])
                raise AssertionError(f"no {what} within {timeout_s} s; last lines:\n{last}")
            if line:
                self.seen.append(line)
                if pred(line):
                    return line


def _json_lines(lines: list[str]) -> Iterator[dict[str, Any]]:
    for line in lines:
        if line.startswith("{"):
            yield json.loads(line)


def _samples(lines: list[str], topic: str) -> list[dict[str, Any]]:
    """The samples of ``topic`` the probe printed (not its matched events)."""
    return [o for o in _json_lines(lines) if o.get("topic") == topic and "data" in o]


def _topic(topic: str, pred: Callable[[Any], bool] = lambda _d: True) -> Callable[[str], bool]:
    def match(line: str) -> bool:
        if not line.startswith("{"):
            return False
        obj = json.loads(line)
        return bool(obj.get("topic") == topic and "data" in obj and pred(obj["data"]))

    return match


def _start_probe(probe: Path, domain: int, namespace: str, *args: str) -> tuple[subprocess.Popen[str], Lines]:
    proc = subprocess.Popen(
        [str(probe), "--domain", str(domain), "--namespace", namespace, "--interface-address", "127.0.0.1",
         *args],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
    )  # fmt: skip
    assert proc.stdout is not None
    lines = Lines(proc.stdout)
    lines.wait_for(lambda x: '"event":"ready"' in x, 30, f"ready from {probe.name}")
    return proc, lines


def test_fast_dds_sees_commands_and_late_state_and_its_estop_latches(probe: Path, tmp_path: Path) -> None:
    domain = 100 + os.getpid() % 100
    namespace = f"/interop_{os.getpid()}"
    config = tmp_path / "ros2.yaml"
    config.write_text(
        "ros2:\n"
        f"  domain_id: {domain}\n  namespace: {namespace}\n"
        "  interface: lo\n  multicast: false\n  peers: [127.0.0.1]\n"
        # a loaded 2-core machine can stall the real-time loop for a few hundred ms: the drives'
        # heartbeat watch of the supervisor is not what this test is about
        "can:\n  drive_heartbeat_timeout_s: 3.0\n  drive_feedback_timeout_s: 3.0\n"
        "acknowledge:\n  long_watchdogs: a loaded test machine, no robot\n",
        encoding="utf-8",
    )
    early, early_lines = _start_probe(probe, domain, namespace, "--listen", "gesture_commands,state",
                                      "--seconds", "240")  # fmt: skip
    demo = subprocess.Popen(
        [sys.executable, "-m", "supervisor", "demo", "--ros2", "--config", str(config), "--verbose"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=(tmp_path / "demo.stderr").open("w"), text=True, bufsize=1,
    )  # fmt: skip
    late: subprocess.Popen[str] | None = None
    try:
        assert demo.stdout is not None
        demo_lines = Lines(demo.stdout)
        demo_lines.wait_for(lambda x: x.startswith("gesture-supervisor demo:"), 60, "the demo's start")
        early_lines.wait_for(_topic("gesture_commands", lambda d: d == "home"), 90, "'home' command")
        assert early.stdin is not None
        early.stdin.write("estop\n")
        early.stdin.flush()
        early_lines.wait_for(_topic("state", lambda d: "remote_estop" in json.loads(d)["causes"]), 30,
                             "state with cause remote_estop")  # fmt: skip
        demo_lines.wait_for(lambda x: x.startswith("scenario finished"), 90, "the end of the scenario")
        time.sleep(1.0)  # the stale-evidence latch after the scenario is the last state change
        last_state_at = max(o["t"] for o in _samples(early_lines.seen, "state"))
        joined_at = time.monotonic()
        late, late_lines = _start_probe(probe, domain, namespace, "--listen", "state", "--until", "state",
                                        "--seconds", "30")  # fmt: skip
        first = json.loads(late_lines.wait_for(_topic("state"), 30, "state for the late subscriber"))
        demo.send_signal(signal.SIGINT)
        assert demo.wait(30) == 0
        demo_lines.wait_for(lambda x: x.startswith("frames:"), 10, "the demo's last line")
    finally:
        for proc in (demo, early, late):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait(10)
    stderr = (tmp_path / "demo.stderr").read_text()

    received = [o["data"] for o in _samples(early_lines.seen, "gesture_commands")]
    echoed = [m.group(1) for x in demo_lines.seen if (m := ECHO_LINE.match(x))]
    assert received == echoed, "\n".join(demo_lines.seen)
    assert received == EXPECTED_COMMANDS, "\n".join(demo_lines.seen[-60:]) + "\n" + stderr[-3000:]

    sent = next(o for o in _json_lines(early_lines.seen) if o.get("event") == "sent")
    assert sent["ok"] is True
    latch = next(m for x in demo_lines.seen if (m := LATCH_LINE.match(x)))
    assert int(latch.group(2)) <= 1, latch.group(0)  # latched by the tick running or the next one
    assert "remote e-stop received on rt" + namespace + "/estop" in stderr

    assert joined_at > last_state_at  # the late subscriber started after the last state sample
    state = json.loads(first["data"])
    assert state["state"] == "estop"
    assert "remote_estop" in state["causes"] and state["command"]["action"] == "estop"


def test_the_daemon_run_publishes_state_and_diagnostics_and_journals_a_remote_estop(
    probe: Path, tmp_path: Path
) -> None:
    # `run` with its services (journal, socket) and no drives answering: it stays latched
    domain = 100 + (os.getpid() + 50) % 100
    namespace = f"/run_{os.getpid()}"
    journal = tmp_path / "journal"
    config = tmp_path / "run.yaml"
    config.write_text(
        f"ros2:\n  enabled: true\n  domain_id: {domain}\n  namespace: {namespace}\n"
        "  interface: lo\n  multicast: false\n  peers: [127.0.0.1]\n"
        f"daemon:\n  socket: {{path: {tmp_path / 'ctl.sock'}}}\n  metrics: {{enabled: false}}\n"
        f"  journal: {{dir: {journal}, flush_interval_s: 0.1}}\n",
        encoding="utf-8",
    )
    listener, lines = _start_probe(probe, domain, namespace, "--listen", "state,diagnostics",
                                   "--seconds", "120")  # fmt: skip
    daemon = subprocess.Popen(
        [sys.executable, "-m", "supervisor", "run", "--config", str(config), "--source",
         f"scenario:{REPO / 'config/scenarios/demo.yaml'}", "--interface", "virtual",
         "--channel", "no-drives", "--startup-timeout", "0.5", "--linger"],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=(tmp_path / "run.stderr").open("w"), text=True,
    )  # fmt: skip
    try:
        diag = json.loads(lines.wait_for(_topic("diagnostics"), 60, "diagnostics")).get("data")
        rows = {s["name"].removeprefix("gesture_supervisor: "): s for s in diag["status"]}
        assert rows["journal"]["level"] == 0 and rows["journal"]["values"]["path"].startswith(str(journal))
        assert rows["drive node 1"]["level"] == 2  # nobody answers on this bus
        lines.wait_for(_topic("state", lambda d: json.loads(d)["state"] == "estop"), 30, "state estop")
        assert listener.stdin is not None
        listener.stdin.write("estop\n")
        listener.stdin.flush()
        lines.wait_for(_topic("state", lambda d: "remote_estop" in json.loads(d)["causes"]), 30,
                       "state with cause remote_estop")  # fmt: skip
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(30) == 0
    finally:
        for proc in (daemon, listener):
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    records = [json.loads(x) for x in (journal / "journal.jsonl").read_text().splitlines()]
    assert any(r["kind"] == "fault" and r.get("cause") == "remote_estop" for r in records)
