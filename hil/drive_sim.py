"""The simulated CiA 402 drive as a process of its own, for the SocketCAN rig (``tests/vcan``).

``python -m hil.drive_sim --interface socketcan --channel vcan0 --node 1 [--profile full|adi-agv]
[--eds FILE]`` (or the console script ``gesture-drive-sim``) runs one
:class:`~supervisor.actuation.simulated_drive.DriveSim` in real time until SIGTERM/SIGINT; SDO
is answered inside its firmware cycle.

Fault injection: ``--fail-after S`` (drive fault, EMCY 0x4210), ``--no-heartbeat-after S``,
``--silent-after S`` (send nothing at all), ``--power-on-after S`` (switched on late),
``--drop-object IDX`` (the object is not in the dictionary: SDO abort 0x06020000),
``--abort-write IDX=CODE`` (SDO writes of IDX are aborted with CODE); at run time ``SIGUSR1``
raises a drive fault, ``SIGUSR2`` stops the heartbeat, or one command per line on stdin:
``fault``, ``heartbeat off``, ``heartbeat on``, ``silent``, ``resume``, ``power off``,
``power on``, ``power cycle``, ``status``, ``quit``.

The process prints one JSON line per event on stdout (``{"event": "ready", ...}`` first, then
``state``, ``fault``, ``watchdog``, ``nmt``, ``power``, ``injected``, ``velocity``), so a test
can wait for it.
"""

from __future__ import annotations

import argparse
import json
import queue
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

import can

from supervisor.actuation.simulated_drive import DriveSim, DriveSimOptions, Profile, wrap_int32


def _abort_spec(text: str) -> tuple[int, int]:
    index, _, code = text.partition("=")
    return int(index, 0), int(code or "0x08000000", 0)


def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="gesture-drive-sim", description=__doc__.split("\n\n")[0])
    p.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    p.add_argument("--channel", default="vcan0", help="python-can channel (default vcan0)")
    p.add_argument("--node", type=int, required=True, help="CANopen node id (1..127)")
    p.add_argument("--profile", choices=[p.value for p in Profile], default=Profile.FULL.value)
    p.add_argument("--eds", type=Path, help="EDS of the dictionary (default config/cia402_drive.eds)")
    p.add_argument("--period", type=float, default=0.01, help="firmware cycle in s (default 0.01)")
    p.add_argument("--acceleration", type=float, default=100_000.0, help="counts/s^2 without 0x6083/0x6084")
    p.add_argument("--quick-stop-deceleration", type=float, default=250_000.0, help="counts/s^2, no 0x6085")
    p.add_argument("--fail-after", type=float, help="raise a drive fault S seconds after start")
    p.add_argument("--no-heartbeat-after", type=float, help="stop the heartbeat S seconds after start")
    p.add_argument("--silent-after", type=float, help="send nothing at all S seconds after start")
    p.add_argument("--power-on-after", type=float, help="stay unpowered S seconds after start")
    p.add_argument("--drop-object", action="append", default=[], type=lambda s: int(s, 0),
                   help="leave this object out of the dictionary (repeatable)")  # fmt: skip
    p.add_argument("--abort-write", action="append", default=[], type=_abort_spec, metavar="IDX=CODE",
                   help="abort SDO writes of IDX with CODE (repeatable)")  # fmt: skip
    p.add_argument("--report-velocity", action="store_true", help="print each change of velocity actual")
    p.add_argument("--duration", type=float, help="exit 0 after S seconds (default: run until SIGTERM)")
    args = p.parse_args(argv)
    if not 1 <= args.node <= 127:
        p.error("--node must be 1..127")
    if args.profile == Profile.ADI_AGV.value and args.eds is None:
        p.error("--profile adi-agv needs --eds (the ADI EDS files are not part of this project)")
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
    elif command == "power off":
        sim.power_off()
    elif command == "power on":
        sim.power_on()
    elif command == "power cycle":
        sim.power_cycle()
    elif command == "status":
        _print_event(
            {
                "event": "status",
                "node": sim.node_id,
                "nmt": sim.nmt_state.name,
                "state": sim.state.value,
                "velocity": round(sim.velocity),
                "position": wrap_int32(sim.position),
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
        profile=Profile(args.profile),
        eds=args.eds,
        acceleration=args.acceleration,
        quick_stop_deceleration=args.quick_stop_deceleration,
        fail_after=args.fail_after,
        no_heartbeat_after=args.no_heartbeat_after,
        silent_after=args.silent_after,
        power_on_after=args.power_on_after,
        drop_objects=tuple(args.drop_object),
        abort_writes=dict(args.abort_write),
    )
    try:
        bus = can.Bus(interface=args.interface, channel=args.channel)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        print(f"gesture-drive-sim: cannot open {args.interface} {args.channel}: {exc}", file=sys.stderr)
        return 1
    stop = threading.Event()
    ready = threading.Event()

    def _on_signal(signum: int, _frame: FrameType | None) -> None:
        if signum == signal.SIGUSR1:
            sim.raise_fault()
        elif signum == signal.SIGUSR2:
            sim.inject.heartbeat_off = True
        else:
            stop.set()

    early: list[dict[str, object]] = []  # what it does while it is built (its boot): after "ready"

    def _on_event(event: dict[str, object]) -> None:
        if ready.is_set():
            _print_event(event)
        else:
            early.append(event)

    try:
        sim = DriveSim(bus, options, on_event=_on_event)
    except (OSError, ValueError, KeyError) as exc:
        bus.shutdown()
        print(f"gesture-drive-sim: cannot load {options.eds_path()}: {exc}", file=sys.stderr)
        return 1
    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGUSR1, signal.SIGUSR2):
        signal.signal(signum, _on_signal)
    commands: queue.Queue[str] = queue.Queue()
    threading.Thread(target=_stdin_commands, args=(commands,), daemon=True, name="stdin").start()
    _print_event({"event": "ready", "node": args.node, "interface": args.interface, "channel": args.channel,
                  "profile": args.profile, "eds": str(options.eds_path())})  # fmt: skip
    ready.set()
    for event in early:
        _print_event(event)
    start = next_t = time.monotonic()
    last_velocity: int | None = None
    try:
        while not stop.is_set():
            now = time.monotonic()
            if args.duration is not None and now - start >= args.duration:
                break
            while not commands.empty():
                if not _apply_command(sim, commands.get_nowait()):
                    stop.set()
            sim.step(now)
            if args.report_velocity and round(sim.velocity) != last_velocity:
                last_velocity = round(sim.velocity)
                _print_event({"event": "velocity", "node": args.node, "t": now, "velocity": last_velocity,
                              "state": sim.state.value})  # fmt: skip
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
