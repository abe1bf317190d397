"""A simulated CiA 402 wheel drive on a CAN bus: a class for in-process use, a process for HIL.

``python -m hil.drive_sim --interface socketcan --channel vcan0 --node 1`` (or the console script
``gesture-drive-sim``) runs one drive in real time until SIGTERM/SIGINT. ``DriveSim`` is the same
drive as a class that the caller steps with its own clock (the ``demo`` and the host tests run it
on python-can's ``virtual`` bus with a fake clock).

What it does, as a real drive in Profile Velocity mode with the fixed PDO mapping of
:mod:`supervisor.actuation.canopen_frames`:

* NMT: sends its boot-up message, starts pre-operational, obeys NMT start/stop/pre-op/reset;
  RPDOs are processed only when operational; heartbeat (0x700+n) every ``heartbeat_period``.
* Power state machine driven by the controlword (tables in :mod:`supervisor.actuation.cia402`);
  fault reset on the rising edge of bit 7.
* In *operation enabled* with mode 3 it follows the target velocity under an acceleration
  limit; *quick stop active* ramps to zero with the quick-stop deceleration and stays there
  until *disable voltage*; position is integrated from the velocity. TPDO1 (statusword, mode,
  velocity actual) and TPDO2 (position actual) every ``tpdo_period``.
* **Watchdog**: once it has seen a valid RPDO1 (DLC 7) and a valid SupervisorHeartbeat (good
  CRC, advancing counter), missing either for ``timeout`` (default 0.2 s) makes it stop by
  itself: quick stop to standstill, then *fault* with EMCY 0x8130 (heartbeat/life guard error).

Fault injection:

* command line: ``--fail-after S`` (drive fault, EMCY 0x4210), ``--no-heartbeat-after S`` (stop
  sending its heartbeat), ``--silent-after S`` (send nothing at all: heartbeat, TPDOs, EMCY),
  seconds after start;
* at run time, either signals: ``SIGUSR1`` raises a drive fault, ``SIGUSR2`` stops the
  heartbeat; or one command per line on stdin: ``fault``, ``heartbeat off``, ``heartbeat on``,
  ``silent``, ``resume`` (heartbeat on, not silent), ``status``, ``quit``.

The process prints one JSON line per event on stdout (``{"event": "ready", ...}`` first, then
``state``, ``fault``, ``watchdog``, ``nmt``, ``injected``), so a test can wait for it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import FrameType

import can

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.cia402 import (
    DRIVE_TRANSITIONS,
    SW_REMOTE,
    SW_TARGET_REACHED,
    SW_VOLTAGE_ENABLED,
    Command,
    DriveState,
    decode_controlword,
    encode_statusword,
)
from supervisor.actuation.supervisor_frames import SupervisorFrameCodec, load_codec
from supervisor.config.can import CanConfig

EMCY_HEARTBEAT_ERROR = 0x8130  # "life guard error or heartbeat error"
EMCY_INJECTED_FAULT = 0x4210  # "excess temperature device"
ERROR_REGISTER_GENERIC = 0x01
_INT32 = 1 << 32


def _wrap_int32(value: float) -> int:
    return ((math.floor(value) + (1 << 31)) % _INT32) - (1 << 31)


@dataclass
class DriveSimOptions:
    """Behaviour of one simulated drive (times in seconds, velocities in counts/s)."""

    node_id: int
    supervisor_heartbeat_id: int = 0x110
    timeout: float = 0.2
    heartbeat_period: float = 0.1
    tpdo_period: float = 0.0  # 0: a TPDO pair on every step
    acceleration: float = 100_000.0  # counts/s^2
    quick_stop_deceleration: float = 250_000.0  # counts/s^2
    fail_after: float | None = None
    no_heartbeat_after: float | None = None
    silent_after: float | None = None


@dataclass
class _Injection:
    fault: bool = False
    heartbeat_off: bool = False
    silent: bool = False
    applied_fault: bool = field(default=False, repr=False)


class DriveSim:
    """One simulated drive. Call :meth:`step` with a monotonic ``now`` at a steady rate."""

    def __init__(
        self,
        bus: can.BusABC,
        options: DriveSimOptions,
        *,
        codec: SupervisorFrameCodec | None = None,
        on_event: Callable[[dict[str, object]], None] | None = None,
    ) -> None:
        self.bus = bus
        self.options = options
        self.node_id = options.node_id
        self._codec = codec or load_codec(CanConfig(heartbeat_frame_id=options.supervisor_heartbeat_id))
        self._on_event = on_event or (lambda _event: None)
        self.nmt_state = co.NmtState.BOOT_UP
        self.state = DriveState.SWITCH_ON_DISABLED
        self.mode = 0
        self.controlword = 0
        self.target_velocity = 0
        self.velocity = 0.0
        self.position = 0.0
        self.inject = _Injection()
        self._start_t: float | None = None
        self._last_step_t: float | None = None
        self._last_heartbeat_t = float("-inf")
        self._last_tpdo_t = float("-inf")
        self._rpdo_t: float | None = None  # None: watchdog not armed yet
        self._sup_heartbeat_t: float | None = None
        self._sup_counter: int | None = None
        self._stop_then_fault: int | None = None  # EMCY code to raise once the quick stop ends
        self.emcy_sent: list[int] = []

    # --- public ---------------------------------------------------------------------------
    def step(self, now: float) -> None:
        """Receive, update the drive, send: one cycle of the drive's firmware (never blocks)."""
        if self._start_t is None:
            self._start_t = now
            self._last_step_t = now
            self._send(co.encode_heartbeat(self.node_id, co.NmtState.BOOT_UP))
            self._set_nmt(co.NmtState.PRE_OPERATIONAL)
        self._apply_schedule(now)
        self._receive(now)
        self._watchdog(now)
        dt = max(0.0, now - (self._last_step_t if self._last_step_t is not None else now))
        self._last_step_t = now
        self._move(dt)
        self._transmit(now)

    def raise_fault(self) -> None:
        """Run-time injection: the drive faults (fault reaction, then fault, EMCY 0x4210)."""
        self.inject.fault = True

    def statusword(self) -> int:
        extra = SW_REMOTE
        if self.state in (
            DriveState.READY_TO_SWITCH_ON,
            DriveState.SWITCHED_ON,
            DriveState.OPERATION_ENABLED,
        ):
            extra |= SW_VOLTAGE_ENABLED
        if self.state == DriveState.OPERATION_ENABLED and abs(self.velocity - self.target_velocity) < 1.0:
            extra |= SW_TARGET_REACHED
        return encode_statusword(self.state, extra)

    # --- internals ------------------------------------------------------------------------
    def _event(self, kind: str, **data: object) -> None:
        self._on_event({"event": kind, "node": self.node_id, **data})

    def _elapsed(self, now: float) -> float:
        return now - (self._start_t if self._start_t is not None else now)

    def _apply_schedule(self, now: float) -> None:
        o, elapsed = self.options, self._elapsed(now)
        if o.fail_after is not None and elapsed >= o.fail_after and not self.inject.applied_fault:
            self.inject.fault = True
        if (
            o.no_heartbeat_after is not None
            and elapsed >= o.no_heartbeat_after
            and not self.inject.heartbeat_off
        ):
            self.inject.heartbeat_off = True
            self._event("injected", what="heartbeat_off")
        if o.silent_after is not None and elapsed >= o.silent_after and not self.inject.silent:
            self.inject.silent = True
            self._event("injected", what="silent")
        if self.inject.fault and not self.inject.applied_fault:
            self.inject.applied_fault = True
            self._event("injected", what="fault")
            self._enter_fault(EMCY_INJECTED_FAULT, "injected")

    def _set_state(self, state: DriveState, why: str) -> None:
        if state != self.state:
            self._event("state", previous=self.state.value, state=state.value, why=why)
            self.state = state

    def _set_nmt(self, state: co.NmtState) -> None:
        if state != self.nmt_state:
            self._event("nmt", state=state.name)
            self.nmt_state = state

    def _enter_fault(self, emcy_code: int, why: str) -> None:
        if self.state == DriveState.OPERATION_ENABLED or (
            self.state == DriveState.QUICK_STOP_ACTIVE and abs(self.velocity) > 0
        ):
            self._set_state(DriveState.FAULT_REACTION_ACTIVE, why)
            self._stop_then_fault = emcy_code
            return
        self._set_state(DriveState.FAULT, why)
        self._emcy(emcy_code)

    def _emcy(self, code: int) -> None:
        self.emcy_sent.append(code)
        self._event("fault" if code else "fault_reset", emcy=f"0x{code:04X}")
        register = ERROR_REGISTER_GENERIC if code else 0
        self._send(co.encode_emcy(co.Emcy(self.node_id, code, register)))

    def _receive(self, now: float) -> None:
        while True:
            try:
                msg = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError):
                return
            if msg is None:
                return
            if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
                continue
            data = bytes(msg.data)
            if msg.arbitration_id == co.NMT_COB_ID:
                self._on_nmt(data)
            elif msg.arbitration_id == co.pdo_cob_id(co.Pdo.RPDO1, self.node_id):
                self._on_rpdo1(data, now)
            elif msg.arbitration_id == self._codec.heartbeat_id:
                self._on_supervisor_heartbeat(data, now)

    def _on_nmt(self, data: bytes) -> None:
        decoded = co.decode_nmt(data)
        if decoded is None or decoded[1] not in (0, self.node_id):
            return
        command = decoded[0]
        if command == co.NmtCommand.START:
            self._set_nmt(co.NmtState.OPERATIONAL)
        elif command == co.NmtCommand.STOP:
            self._set_nmt(co.NmtState.STOPPED)
        elif command == co.NmtCommand.ENTER_PRE_OPERATIONAL:
            self._set_nmt(co.NmtState.PRE_OPERATIONAL)
        else:  # reset node / communication: boot again, unpowered
            self._set_state(DriveState.SWITCH_ON_DISABLED, "nmt reset")
            self.velocity = 0.0
            self._rpdo_t = self._sup_heartbeat_t = None
            self._send(co.encode_heartbeat(self.node_id, co.NmtState.BOOT_UP))
            self.nmt_state = co.NmtState.BOOT_UP
            self._set_nmt(co.NmtState.PRE_OPERATIONAL)

    def _on_rpdo1(self, data: bytes, now: float) -> None:
        if self.nmt_state != co.NmtState.OPERATIONAL:
            return
        pdo = co.decode_rpdo1(data)
        if pdo is None:
            return
        self._rpdo_t = now
        previous_cw, self.controlword = self.controlword, pdo.controlword
        self.mode = pdo.mode
        self.target_velocity = pdo.target_velocity
        command = decode_controlword(pdo.controlword)
        if command == Command.FAULT_RESET and previous_cw & 0x80:
            return  # fault reset acts on the rising edge only
        if command is None or self.state == DriveState.FAULT_REACTION_ACTIVE:
            return
        nxt = DRIVE_TRANSITIONS.get((self.state, command))
        if nxt is None:
            return
        if self.state == DriveState.FAULT and nxt == DriveState.SWITCH_ON_DISABLED:
            self._stop_then_fault = None
            self._emcy(0x0000)  # error reset
        self._set_state(nxt, command.value)

    def _on_supervisor_heartbeat(self, data: bytes, now: float) -> None:
        checked = self._codec.decode_heartbeat(data)
        if checked is None or not checked.crc_ok:
            return
        counter = checked.fields.counter
        if self._sup_counter is not None and counter == self._sup_counter:
            return  # a repeated frame proves nothing about the sender being alive
        self._sup_counter = counter
        self._sup_heartbeat_t = now

    def _watchdog(self, now: float) -> None:
        limit = self.options.timeout
        late_rpdo = self._rpdo_t is not None and now - self._rpdo_t > limit
        late_heartbeat = self._sup_heartbeat_t is not None and now - self._sup_heartbeat_t > limit
        if not (late_rpdo or late_heartbeat):
            return
        what = "rpdo" if late_rpdo else "supervisor_heartbeat"
        self._event("watchdog", missing=what)
        self._rpdo_t = self._sup_heartbeat_t = None  # re-armed by the next valid frames
        self._sup_counter = None
        if self.state == DriveState.OPERATION_ENABLED:
            self._set_state(DriveState.QUICK_STOP_ACTIVE, f"watchdog: no {what}")
            self._stop_then_fault = EMCY_HEARTBEAT_ERROR
        elif self.state not in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            self._enter_fault(EMCY_HEARTBEAT_ERROR, f"watchdog: no {what}")

    def _move(self, dt: float) -> None:
        o = self.options
        if self.state == DriveState.OPERATION_ENABLED:
            target = float(self.target_velocity) if self.mode == co.PROFILE_VELOCITY_MODE else 0.0
            limit = o.acceleration * dt
        elif self.state in (DriveState.QUICK_STOP_ACTIVE, DriveState.FAULT_REACTION_ACTIVE):
            target, limit = 0.0, o.quick_stop_deceleration * dt
        else:
            target, limit = 0.0, math.inf  # unpowered: no torque (the sim does not coast)
        previous = self.velocity
        self.velocity = previous + max(-limit, min(limit, target - previous))
        self.position += (previous + self.velocity) / 2.0 * dt
        if self._stop_then_fault is not None and self.velocity == 0.0:
            code, self._stop_then_fault = self._stop_then_fault, None
            self._set_state(DriveState.FAULT, "stopped after fault reaction")
            self._emcy(code)

    def _transmit(self, now: float) -> None:
        o = self.options
        if now - self._last_heartbeat_t >= o.heartbeat_period - 1e-9:
            self._last_heartbeat_t = now
            if not self.inject.heartbeat_off:
                self._send(co.encode_heartbeat(self.node_id, self.nmt_state))
        if self.nmt_state == co.NmtState.OPERATIONAL and now - self._last_tpdo_t >= o.tpdo_period - 1e-9:
            self._last_tpdo_t = now
            velocity = round(self.velocity)
            self._send(co.encode_tpdo1(self.node_id, co.Tpdo1(self.statusword(), velocity, self.mode)))
            self._send(co.encode_tpdo2(self.node_id, co.Tpdo2(_wrap_int32(self.position))))

    def _send(self, frame: co.Frame) -> None:
        if self.inject.silent:
            return
        msg = can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False)
        # a drive on a dead bus keeps running; the watchdog on the far side notices
        with contextlib.suppress(can.CanError, OSError):
            self.bus.send(msg)


# --- process ----------------------------------------------------------------------------------
def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="gesture-drive-sim", description=__doc__.split("\n\n")[0])
    p.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    p.add_argument("--channel", default="vcan0", help="python-can channel (default vcan0)")
    p.add_argument("--node", type=int, required=True, help="CANopen node id (1..127)")
    p.add_argument(
        "--supervisor-heartbeat-id", type=lambda s: int(s, 0), default=0x110, help="id of SupervisorHeartbeat"
    )
    p.add_argument("--timeout", type=float, default=0.2, help="watchdog timeout in s (default 0.2)")
    p.add_argument("--period", type=float, default=0.01, help="firmware cycle in s (default 0.01)")
    p.add_argument("--heartbeat-period", type=float, default=0.1, help="own heartbeat period in s")
    p.add_argument("--acceleration", type=float, default=100_000.0, help="counts/s^2")
    p.add_argument("--quick-stop-deceleration", type=float, default=250_000.0, help="counts/s^2")
    p.add_argument("--fail-after", type=float, help="raise a drive fault S seconds after start")
    p.add_argument("--no-heartbeat-after", type=float, help="stop the heartbeat S seconds after start")
    p.add_argument("--silent-after", type=float, help="send nothing at all S seconds after start")
    p.add_argument("--duration", type=float, help="exit 0 after S seconds (default: run until SIGTERM)")
    args = p.parse_args(argv)
    if not 1 <= args.node <= 127:
        p.error("--node must be 1..127")
    return args


def _stdin_commands(commands: queue.Queue[str]) -> None:
    for line in sys.stdin:
        commands.put(line.strip().lower())
    commands.put("eof")


def _apply_command(sim: DriveSim, command: str) -> bool:
    """Apply one stdin command; False means quit."""
    if command == "fault":
        sim.raise_fault()
    elif command == "heartbeat off":
        sim.inject.heartbeat_off = True
    elif command == "heartbeat on":
        sim.inject.heartbeat_off = False
    elif command == "silent":
        sim.inject.silent = True
    elif command == "resume":
        sim.inject.silent = sim.inject.heartbeat_off = False
    elif command == "status":
        _print_event(
            {
                "event": "status",
                "node": sim.node_id,
                "nmt": sim.nmt_state.name,
                "state": sim.state.value,
                "velocity": round(sim.velocity),
                "position": _wrap_int32(sim.position),
                "inject": repr(sim.inject),
            }
        )
    elif command == "quit":
        return False
    elif command and command != "eof":
        _print_event({"event": "error", "node": sim.node_id, "unknown_command": command})
    return True


def _print_event(event: dict[str, object]) -> None:
    print(json.dumps(event), flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one simulated drive in real time (see the module docstring)."""
    args = _parse_args(argv)
    options = DriveSimOptions(
        node_id=args.node,
        supervisor_heartbeat_id=args.supervisor_heartbeat_id,
        timeout=args.timeout,
        heartbeat_period=args.heartbeat_period,
        acceleration=args.acceleration,
        quick_stop_deceleration=args.quick_stop_deceleration,
        fail_after=args.fail_after,
        no_heartbeat_after=args.no_heartbeat_after,
        silent_after=args.silent_after,
    )
    try:
        bus = can.Bus(interface=args.interface, channel=args.channel)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        print(f"gesture-drive-sim: cannot open {args.interface} {args.channel}: {exc}", file=sys.stderr)
        return 1
    stop = threading.Event()

    def _on_signal(signum: int, _frame: FrameType | None) -> None:
        if signum == signal.SIGUSR1:
            sim.raise_fault()
        elif signum == signal.SIGUSR2:
            sim.inject.heartbeat_off = True
        else:
            stop.set()

    sim = DriveSim(bus, options, on_event=_print_event)
    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGUSR1, signal.SIGUSR2):
        signal.signal(signum, _on_signal)
    commands: queue.Queue[str] = queue.Queue()
    threading.Thread(target=_stdin_commands, args=(commands,), daemon=True, name="stdin").start()
    _print_event({"event": "ready", "node": args.node, "interface": args.interface, "channel": args.channel})
    start = next_t = time.monotonic()
    try:
        while not stop.is_set():
            now = time.monotonic()
            if args.duration is not None and now - start >= args.duration:
                break
            while not commands.empty():
                if not _apply_command(sim, commands.get_nowait()):
                    stop.set()
            sim.step(now)
            next_t += args.period
            delay = next_t - time.monotonic()
            if delay < -args.period:  # overrun (e.g. host paused): resynchronise, do not burst
                next_t = time.monotonic()
            elif delay > 0:
                stop.wait(delay)
    finally:
        bus.shutdown()
    _print_event({"event": "exit", "node": args.node})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
