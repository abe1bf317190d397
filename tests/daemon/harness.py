"""Runs the real ``gesture-supervisor run`` as a subprocess for the daemon tests.

On this host the bus is python-can's ``virtual`` interface, which does not cross processes: the
daemon runs with no drive answering, so it stays latched with ``drive_config`` (a real
fault, reported as on a robot whose drives are off). What needs drives answering on the bus
(stop frames, bus down/up, drive faults, SIGKILL → drives stop) is in
``tests/vcan/test_daemon_services_vcan.py``; READY=1 and operator resets against live drives are
in ``test_services_in_loop.py`` (in-process, real virtual bus).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML

from supervisor.daemon.control_socket import request
from supervisor.errors import ControlSocketError

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "supervisor"]
START_TIMEOUT_S = 30.0


def wait_for(condition: Callable[[], Any], timeout: float, what: str, poll: float = 0.05) -> Any:
    """Poll until ``condition()`` is truthy; its value, or AssertionError naming ``what``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def write_yaml(path: Path, data: object) -> Path:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    with open(path, "w", encoding="utf-8") as handle:
        yaml.dump(data, handle)
    return path


def cli(*args: str, env: dict[str, str] | None = None, user: str | None = None, timeout: float = 30.0
        ) -> subprocess.CompletedProcess[str]:  # fmt: skip
    """Run ``gesture-supervisor ARGS`` (optionally as another user, through ``runuser``)."""
    argv = [*CLI, *args]
    if user is not None:
        argv = ["runuser", "-u", user, "--", *argv]
    return subprocess.run(
        argv, capture_output=True, text=True, timeout=timeout, check=False, cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})},
    )  # fmt: skip


class Daemon:
    """One daemon process with its own config, socket, journal and log file."""

    def __init__(self, work: Path, daemon_cfg: dict[str, object] | None = None, **config: object) -> None:
        self.work = work
        self.work.mkdir(parents=True, exist_ok=True)
        os.chmod(self.work, 0o755)  # other users (permission tests) must reach the socket
        self.socket = work / "control.sock"
        self.journal_dir = work / "journal"
        daemon: dict[str, Any] = {
            "socket": {"path": str(self.socket)},
            "metrics": {"port": 0},
            "journal": {"dir": str(self.journal_dir), "flush_interval_s": 0.1},
        }
        for key, value in (daemon_cfg or {}).items():
            daemon[key] = {**daemon.get(key, {}), **value} if isinstance(value, dict) else value
        self.incidents_dir = work / "incidents"
        self.config_data: dict[str, Any] = {
            # no drive answers here: both stay 'waiting for boot-up' (drive_config), probed briefly
            "can": {"interface": "virtual", "channel": f"daemon-test-{os.getpid()}-{id(self)}",
                    "sdo_timeout_s": 0.05, "boot_retries": 1},
            "daemon": daemon,
            "recorder": {"dir": str(self.incidents_dir)},  # never the user's state directory
            **config,
        }
        self.config = write_yaml(work / "config.yaml", self.config_data)
        self.log = work / "daemon.log"
        self.proc: subprocess.Popen[bytes] | None = None

    def scenario(self, duration: float = 600.0, steps: Sequence[dict[str, object]] = ()) -> Path:
        return write_yaml(
            self.work / "scenario.yaml",
            {"rate_hz": 20, "duration": duration, "steps": list(steps) or [{"t": 0.0, "hand": None}]},
        )

    def start(self, *extra: str, source: str | None = None, env: dict[str, str] | None = None,
              wait_socket: bool = True, launcher: Sequence[str] = CLI) -> Daemon:  # fmt: skip
        source = source or f"scenario:{self.scenario()}"
        with open(self.log, "wb") as log:
            self.proc = subprocess.Popen(
                [*launcher, "run", "--config", str(self.config), "--source", source, *extra],
                stdout=log, stderr=subprocess.STDOUT, cwd=REPO,
                env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})},
            )  # fmt: skip
        if wait_socket:
            wait_for(lambda: self.status_or_none() is not None or not self.alive, START_TIMEOUT_S, "socket")
            assert self.alive, self.log_text()
        return self

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def log_text(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def status_or_none(self) -> dict[str, Any] | None:
        # the protocol `status --json` speaks, in this process: polling through a new CLI process
        # each time cost about a second per poll (imports) and dominated the daemon tests
        # (`gesture-supervisor status` itself is tested where its output matters)
        try:
            reply = request(self.socket, {"cmd": "status"}, timeout_s=2.0)
        except ControlSocketError:
            return None
        # before the loop's first tick (and its signal handlers) the daemon answers with its boot
        # snapshot, estop (startup) without rates: that is not a running daemon yet
        return reply if reply.get("ok") and "rates" in reply else None

    def status(self) -> dict[str, Any]:
        status = self.status_or_none()
        assert status is not None, self.log_text()
        return status

    def wait_status(self, predicate: Callable[[dict[str, Any]], bool], what: str, timeout: float = 15.0
                    ) -> dict[str, Any]:  # fmt: skip
        def check() -> dict[str, Any] | None:
            status = self.status_or_none()
            try:
                return status if status is not None and predicate(status) else None
            except KeyError:  # the first snapshots lack what only later ticks measure (rates)
                return None

        result: dict[str, Any] = wait_for(check, timeout, what, poll=0.1)
        return result

    def ticks(self) -> int:
        """Control ticks run so far: one ``core`` latency observation per tick (metrics endpoint)."""
        endpoint = self.status()["metrics"]
        assert endpoint, "the daemon serves no metrics"
        body = urllib.request.urlopen(endpoint, timeout=5).read().decode()
        prefix = 'gesture_supervisor_stage_latency_seconds_count{stage="core"} '
        line = next((line for line in body.splitlines() if line.startswith(prefix)), None)
        return 0 if line is None else int(float(line[len(prefix):]))

    def wait_ticks(self, count: int, timeout: float = 30.0) -> None:
        """Wait until the loop has run ``count`` more ticks: time on the daemon's clock, not ours
        (a loaded machine runs fewer ticks per second of sleep)."""
        start = self.ticks()
        wait_for(lambda: self.ticks() >= start + count or not self.alive, timeout, f"{count} ticks", 0.1)

    def journal(self, *args: str) -> list[dict[str, Any]]:
        done = cli("journal", "--json", "--dir", str(self.journal_dir), *args)
        assert done.returncode == 0, done.stderr
        return [json.loads(line) for line in done.stdout.splitlines()]

    def signal(self, signum: int) -> None:
        assert self.proc is not None
        self.proc.send_signal(signum)

    def wait(self, timeout: float = 15.0) -> int:
        assert self.proc is not None
        return self.proc.wait(timeout)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
