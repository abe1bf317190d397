"""Helpers of the vcan suite (imported by its conftest and tests).

* :func:`probe`: is the SocketCAN target usable here?
* :class:`Recorder`: the bus recorder, every frame on the channel with its kernel timestamp.
* :class:`Proc`: a separate process (daemon, drive simulator) with its output in a log file.
* :func:`set_link`: ``ip link set vcan0 up/down`` through the ``SIOCSIFFLAGS`` ioctl, because
  the VM guest runs the host's userland, which need not have iproute2.

Times inside the VM are 10-30x slower than on the host: every wait here has a generous timeout
and returns as soon as its condition holds.
"""

from __future__ import annotations

import bisect
import fcntl
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import can

if TYPE_CHECKING:
    from supervisor.actuation.canopen_frames import Rpdo1, Tpdo1
    from supervisor.actuation.cia402 import DriveState
    from supervisor.actuation.supervisor_frames import EStopFields, HeartbeatFields

ENV = "GESTURE_SUPERVISOR_TEST_CAN"
REPO = Path(__file__).resolve().parents[2]

_SIOCGIFFLAGS = 0x8913
_SIOCSIFFLAGS = 0x8914
_IFF_UP = 0x1


@dataclass(frozen=True)
class CanTarget:
    """The SocketCAN interface under test."""

    interface: str
    channel: str

    def bus(self, **kwargs: Any) -> can.BusABC:
        """A new python-can bus on the channel (close it, or use it as a context manager)."""
        return can.Bus(interface=self.interface, channel=self.channel, **kwargs)


def probe(spec: str) -> CanTarget | str:
    """The target named by ``spec`` (``socketcan:CHANNEL``) if usable, else why not."""
    interface, sep, channel = spec.partition(":")
    if not sep or interface != "socketcan" or not channel:
        return f"{ENV}={spec!r}: expected 'socketcan:CHANNEL'"
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no AF_CAN socket support"
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((channel,))
    except OSError as exc:
        return (
            f"SocketCAN {channel} not usable here ({exc.strerror or exc}); "
            "run hil/run-vcan-tests (boots a CAN-capable VM when the kernel has no CAN)"
        )
    return CanTarget(interface, channel)


def set_link(channel: str, up: bool) -> None:
    """Set a network interface up or down (needs CAP_NET_ADMIN: root in the VM).

    Raises:
        OSError: the ioctl failed (no such interface, no permission).
    """
    with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
        ifreq = struct.pack("16sH", channel.encode(), 0)
        (flags,) = struct.unpack_from("H", fcntl.ioctl(sock.fileno(), _SIOCGIFFLAGS, ifreq), 16)
        flags = flags | _IFF_UP if up else flags & ~_IFF_UP
        fcntl.ioctl(sock.fileno(), _SIOCSIFFLAGS, struct.pack("16sH", channel.encode(), flags))


def wait_until(condition: Callable[[], object], timeout: float, what: str, poll: float = 0.1) -> object:
    """Poll ``condition`` until it returns something truthy; fail the test after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(poll)


class Recorder:
    """Records every frame on the channel from a background thread (the suite's bus recorder).

    The socket is opened when the recorder is built, so nothing sent after that is missed
    (within the kernel's receive buffer, which is enlarged for the fuzz test).
    """

    def __init__(self, target: CanTarget) -> None:
        self._bus = target.bus()
        sock = getattr(self._bus, "socket", None)
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 * 1024 * 1024)
        self._by_id: dict[int, list[can.Message]] = {}  # standard ids only, in arrival order
        self._lock = threading.Lock()
        self._running = True
        self.errors: list[str] = []
        self._thread = threading.Thread(target=self._run, name="vcan-recorder", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self._running:
            try:
                msg = self._bus.recv(timeout=0.1)
            except (can.CanError, OSError) as exc:  # the link is down for a while in one test
                self.errors.append(str(exc))
                time.sleep(0.1)
                continue
            if msg is not None and not msg.is_extended_id and not msg.is_error_frame:
                with self._lock:
                    self._by_id.setdefault(msg.arbitration_id, []).append(msg)

    def frames(self, ids: Sequence[int], since: float = 0.0) -> list[can.Message]:
        """Recorded frames with these (standard) ids received at or after ``since``, in time order."""
        out: list[can.Message] = []
        with self._lock:
            for arbitration_id in ids:
                frames = self._by_id.get(arbitration_id, [])
                out += frames[bisect.bisect_left(frames, since, key=lambda m: m.timestamp) :]
        if len(ids) > 1:
            out.sort(key=lambda m: m.timestamp)
        return out

    def send(self, arbitration_id: int, data: bytes) -> None:
        """Send a frame from the recorder's own socket (the panel); it is not recorded."""
        self.send_message(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))

    def send_message(self, msg: can.Message) -> None:
        """Send from the recorder's own socket (not recorded); waits while the tx queue is full.

        Raises:
            can.CanOperationError: the queue stayed full for about a second.
        """
        for attempt in range(500):
            try:
                self._bus.send(msg)
                return
            except can.CanOperationError:  # ENOBUFS: the queue is full, let it drain
                if attempt == 499:
                    raise
                time.sleep(0.002)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5)
        self._bus.shutdown()


class Proc:
    """A process of the test (daemon, drive simulator) with stdout and stderr in one log file."""

    def __init__(
        self, name: str, argv: Sequence[str], log_dir: Path, env: dict[str, str] | None = None,
        *, stdin: bool = False,
    ) -> None:  # fmt: skip
        self.name = name
        self.argv = list(argv)
        self.log_path = log_dir / f"{name}.log"
        full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        with open(self.log_path, "wb") as log:
            self.popen = subprocess.Popen(
                self.argv,
                stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                cwd=REPO,
                env=full_env,
            )
        self.started = time.time()

    @property
    def alive(self) -> bool:
        return self.popen.poll() is None

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def signal(self, signum: int) -> None:
        self.popen.send_signal(signum)

    def command(self, line: str) -> None:
        """One line on the process's stdin (a drive simulator's run-time commands: ``power cycle``)."""
        assert self.popen.stdin is not None, f"{self.name} was started without stdin"
        self.popen.stdin.write(line.encode() + b"\n")
        self.popen.stdin.flush()

    def wait(self, timeout: float) -> int:
        """Exit status; fails the test (with the log) when the process does not end in time."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{self.name} still running after {timeout:g} s:\n{self.tail()}") from None

    def stop(self) -> None:
        """SIGTERM, then SIGKILL if it lingers (teardown)."""
        if self.alive:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()

    def tail(self, lines: int = 40) -> str:
        text = self.log().splitlines()[-lines:]
        return f"--- {self.name} (exit {self.popen.poll()}) {' '.join(self.argv)}\n" + "\n".join(text)


def python_argv(*args: str) -> list[str]:
    """Command line that runs the project's Python (the venv running the tests)."""
    return [sys.executable, *args]


# --------------------------------------------------------------------------------------------
# the rig: daemon + two drive simulators + recorder on one channel

# Everything inside the VM is ~15x slower than on the host: the rig's timeouts are about 10x the
# defaults so that only a real failure (not a slow tick) trips them. The tests check frames and
# their order, never how fast they came.
# the drives' consumer heartbeat (0x1016, set at boot): they stop after this without our NMT
# heartbeat. A loaded VM stalls the daemon for over 2 s at times (seen: a 2 s watchdog tripped
# while the daemon lived), hence 4 s.
DRIVE_TIMEOUT_S = 4.0
_RIG_DRIVE = {"consumer_heartbeat_ms": int(DRIVE_TIMEOUT_S * 1000)}
RIG_CONFIG: dict[str, object] = {
    "control": {"rate_hz": 20.0, "evidence_stale_timeout_s": 3.0, "hand_lost_timeout_s": 0.5},
    "can": {
        "supervisor_heartbeat_period_s": 0.1,
        "estop_repeat_period_s": 0.2,
        "drive_heartbeat_timeout_s": 3.0,
        "drive_feedback_timeout_s": 3.0,
        "quick_stop_confirm_timeout_s": 2.0,
        "stop_timeout_s": 8.0,
        "enable_timeout_s": 5.0,
        "fault_reset_retry_s": 1.0,
        "nmt_start_retry_s": 1.0,
        "sdo_timeout_s": 5.0,  # a drive process answers SDO in its firmware cycle, slowly in the VM
        "left_drive": _RIG_DRIVE,
        "right_drive": _RIG_DRIVE,
    },
    "daemon": {"metrics": {"enabled": False}, "watchdog": {"enabled": False}},
    # the incident recorder's writer would compete with a loop already 15x slower; its tests are
    # on the host (tests/recording, tests/daemon/test_recording.py)
    "recorder": {"enabled": False},
    # the separation distance's reaction time includes one control period (checked at load)
    "proximity": {"separation": {"control_period_s": 0.05}},
    # the timeouts above are beyond the safety bounds of a robot's config: say so, by name
    "acknowledge": {"long_watchdogs": "the vcan VM runs Python 10-30x slower; a test rig, no robot"},
}
DRIVE_PERIOD_S = 0.02  # firmware cycle of the simulators (a TPDO pair per cycle), 10 ms by default
PROCESS_START_TIMEOUT_S = 300.0  # a process importing can/canopen/cantools/pydantic in the VM; the
# daemon took 100 s to its first heartbeat with the host at load 10 (its reload child imports beside it)
STATE_TIMEOUT_S = 30.0  # a decision the daemon should take within a few ticks


def _merge(base: dict[str, object], extra: dict[str, object]) -> dict[str, object]:
    out = dict(base)
    for key, value in extra.items():
        old = out.get(key)
        out[key] = _merge(old, value) if isinstance(old, dict) and isinstance(value, dict) else value
    return out


T = TypeVar("T")


@dataclass(frozen=True)
class Stamped(Generic[T]):
    """A decoded frame with its kernel receive time."""

    t: float
    value: T


class Rig:
    """Daemon, drive simulators and the recorder of one test, all on the same channel."""

    def __init__(self, target: CanTarget, recorder: Recorder, work: Path) -> None:
        # imported here so that collecting the suite on a host without CAN stays cheap
        from supervisor.actuation.supervisor_frames import load_codec
        from supervisor.config.can import CanConfig

        self.target = target
        self.recorder = recorder
        self.work = work
        self.can_cfg = CanConfig(channel=target.channel)
        self.codec = load_codec(self.can_cfg)
        self.nodes = (self.can_cfg.left_node_id, self.can_cfg.right_node_id)
        self.procs: list[Proc] = []
        self.reset_counter = 0
        self.timings: dict[str, float] = {}  # start-up costs, printed by the fixture (pytest -s)

    # --- processes ------------------------------------------------------------------------
    def start(self, name: str, argv: Sequence[str], *, stdin: bool = False) -> Proc:
        proc = Proc(name, argv, self.work, stdin=stdin)
        self.procs.append(proc)
        return proc

    def drive_argv(self, node: int, *extra: str) -> list[str]:
        return python_argv(
            "-m", "hil.drive_sim", "--interface", self.target.interface, "--channel", self.target.channel,
            "--node", str(node), "--period", str(DRIVE_PERIOD_S), *extra,
        )  # fmt: skip

    def start_drives(
        self, extra: dict[int, Sequence[str]] | None = None, nodes: Sequence[int] | None = None
    ) -> dict[int, Proc]:
        """The drive simulators (both, or ``nodes``), started together, each taking run-time
        commands on stdin (:meth:`Proc.command`); returns once they send heartbeats."""
        since = time.time()
        drives = {
            n: self.start(f"drive{n}", self.drive_argv(n, *(extra or {}).get(n, ())), stdin=True)
            for n in (self.nodes if nodes is None else nodes)
        }
        for node, proc in drives.items():

            def up(n: int = node, p: Proc = proc) -> bool:
                return bool(self.recorder.frames([0x700 + n], since)) or not p.alive

            wait_until(up, PROCESS_START_TIMEOUT_S, f"heartbeat of drive {node}")
            assert proc.alive, proc.tail()
        self.timings["drives_up_s"] = time.time() - since
        return drives

    def write_config(self, extra: dict[str, object] | None = None) -> Path:
        import json

        cfg = _merge(
            RIG_CONFIG, {"can": {"interface": self.target.interface, "channel": self.target.channel}}
        )
        cfg = _merge(
            cfg,
            {
                "daemon": {
                    "socket": {"path": str(self.work / "control.sock")},
                    "journal": {"dir": str(self.work / "journal")},
                }
            },
        )
        cfg = _merge(cfg, extra or {})
        path = self.work / "config.yaml"
        path.write_text(json.dumps(cfg, indent=2) + "\n")  # JSON is YAML 1.2
        return path

    def write_scenario(self, steps: Sequence[object], duration: float, rate_hz: float = 5.0) -> Path:
        """A scenario file; a low evidence rate because a reset pulse lasts one evidence frame, and
        a tick that comes late in the VM must still see it."""
        import json

        path = self.work / "scenario.yaml"
        path.write_text(
            json.dumps({"rate_hz": rate_hz, "duration": duration, "steps": list(steps)}, indent=2) + "\n"
        )
        return path

    def start_daemon(self, scenario: Path, config_extra: dict[str, object] | None = None) -> Proc:
        """``gesture-supervisor run`` on a scenario; returns once its first heartbeat is on the bus."""
        config = self.write_config(config_extra)
        since = time.time()
        daemon = self.start(
            "daemon",
            python_argv(
                "-m", "supervisor", "run", "--config", str(config), "--source", f"scenario:{scenario}"
            ),
        )
        wait_until(
            lambda: self.heartbeats(since) or not daemon.alive,
            PROCESS_START_TIMEOUT_S,
            "the daemon's first heartbeat",
        )
        assert daemon.alive, daemon.tail()
        self.timings["daemon_first_heartbeat_s"] = time.time() - since
        return daemon

    def stop_all(self) -> None:
        for proc in self.procs:
            proc.stop()

    def report(self) -> str:
        timings = " ".join(f"{k}={v:.1f}" for k, v in self.timings.items())
        return "\n".join([f"rig timings: {timings}", *(p.tail() for p in self.procs)])

    # --- decoded traffic ------------------------------------------------------------------
    def decoded(
        self, frame_id: int, decode: Callable[[bytes], T | None], since: float = 0.0
    ) -> list[Stamped[T]]:
        """Recorded frames on ``frame_id`` that ``decode`` accepts (it returns None for the rest)."""
        out = []
        for msg in self.recorder.frames([frame_id], since):
            value = decode(bytes(msg.data))
            if value is not None:
                out.append(Stamped(msg.timestamp, value))
        return out

    def heartbeats(self, since: float = 0.0) -> list[Stamped[HeartbeatFields]]:
        """SupervisorHeartbeats with a good CRC."""

        def decode(data: bytes) -> HeartbeatFields | None:
            checked = self.codec.decode_heartbeat(data)
            return checked.fields if checked is not None and checked.crc_ok else None

        return self.decoded(self.codec.heartbeat_id, decode, since)

    def estops(self, since: float = 0.0) -> list[Stamped[EStopFields]]:
        """EStop frames with a good CRC."""

        def decode(data: bytes) -> EStopFields | None:
            checked = self.codec.decode_estop(data)
            return checked.fields if checked is not None and checked.crc_ok else None

        return self.decoded(self.codec.estop_id, decode, since)

    def rpdos(self, node: int, since: float = 0.0) -> list[Stamped[Rpdo1]]:
        """RPDO1 frames to ``node``."""
        from supervisor.actuation import canopen_frames as co

        return self.decoded(co.pdo_cob_id(co.Pdo.RPDO1, node), co.decode_rpdo1, since)

    def tpdo1s(self, node: int, since: float = 0.0) -> list[Stamped[tuple[DriveState | None, Tpdo1]]]:
        """TPDO1 frames of ``node`` with the drive state their statusword reports."""
        from supervisor.actuation import canopen_frames as co
        from supervisor.actuation.cia402 import decode_statusword

        def decode(data: bytes) -> tuple[DriveState | None, Tpdo1] | None:
            pdo = co.decode_tpdo1(data)
            return None if pdo is None else (decode_statusword(pdo.statusword), pdo)

        return self.decoded(co.pdo_cob_id(co.Pdo.TPDO1, node), decode, since)

    def wait_heartbeat(
        self, predicate: Callable[[HeartbeatFields], bool], what: str, since: float = 0.0
    ) -> Stamped[HeartbeatFields]:
        """The first heartbeat (after ``since``) that satisfies ``predicate``."""

        def find() -> Stamped[HeartbeatFields] | None:
            return next((b for b in self.heartbeats(since) if predicate(b.value)), None)

        found = wait_until(find, STATE_TIMEOUT_S, what)
        assert isinstance(found, Stamped)
        return found

    def heartbeats_through(self, since: float, until: float, what: str) -> list[Stamped[HeartbeatFields]]:
        """Every heartbeat from ``since`` on, once the recording reaches ``until`` (wall time).

        Instead of sleeping and sampling the newest frame: a loaded VM delays the frames, the
        recording still has every one of them, in order.
        """
        timeout = STATE_TIMEOUT_S + max(0.0, until - time.time())
        wait_until(lambda: self.heartbeats(until), timeout, f"heartbeats through {what}")
        return self.heartbeats(since)

    # --- operator panel -------------------------------------------------------------------
    def send_reset(self, pressed: bool, *, counter: int | None = None, frame_id: int | None = None,
                   corrupt_crc: bool = False) -> int:  # fmt: skip
        """A ResetRequest as the panel sends it; the counter advances unless one is given."""
        from supervisor.actuation.supervisor_frames import ResetFields

        if counter is None:
            self.reset_counter = (self.reset_counter + 1) % 256
            counter = self.reset_counter
        frame = self.codec.encode_reset(
            ResetFields(pressed, counter), frame_id=frame_id, corrupt_crc=corrupt_crc
        )
        self.recorder.send(frame.arbitration_id, frame.data)
        return counter

    def press_reset(self) -> None:
        """A clean button press: released, pressed, released (three advancing counters)."""
        for pressed in (False, True, False):
            self.send_reset(pressed)
            time.sleep(0.05)
