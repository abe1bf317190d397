"""``gesture-supervisor status``: state, cause, persons, drives and rates of the running daemon."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from supervisor.cli._control import add_socket_command, socket_path
from supervisor.daemon.blocking import perception_text
from supervisor.daemon.control_socket import request
from supervisor.errors import ControlSocketError

WAIT_S = 30.0
_SIMULATED = "SIMULATED (in this process, --simulated-drives); "
_POLL_S = 0.5


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    add_socket_command(
        sub, "status", "show the running daemon's state (over its control socket)", run,
        {0: "the daemon answered", 1: "no daemon on the socket (after --wait), or it refused",
         2: "bad config or arguments"},
    )  # fmt: skip
    parser = sub.choices["status"]
    parser.add_argument(
        "--wait", type=float, default=WAIT_S, metavar="S",
        help=f"wait up to S s for a daemon still starting (loading models); default {WAIT_S:g}, 0: ask once",
    )  # fmt: skip


def _fmt_persons(persons: list[dict[str, Any]]) -> str:
    if not persons:
        return "none in view"
    return ", ".join(f"{p.get('distance_m', '?')} m" for p in persons)


def _fmt_drives(drives: dict[str, Any]) -> str:
    if not drives:
        return "-"
    parts = []
    for name, info in drives.items():
        if isinstance(info, dict):
            fields = " ".join(f"{k}={'-' if v is None else v}" for k, v in info.items())
            parts.append(f"{name}: {fields}")
        else:
            parts.append(f"{name}: {info}")
    return "; ".join(parts)


def _fmt_pose(pose: dict[str, Any] | None) -> str:
    if not pose:
        return "- (no odometry yet)"
    return f"x={pose['x_m']:+.3f} m y={pose['y_m']:+.3f} m theta={pose['theta_rad']:+.3f} rad (odometry)"


def _fmt_wheels(wheels: dict[str, Any] | None) -> str:
    if not wheels:
        return "-"
    return (f"left {wheels['left_counts_s']:+d} right {wheels['right_counts_s']:+d} counts/s = "
            f"{wheels['linear_mps']:+.2f} m/s {wheels['angular_radps']:+.2f} rad/s")  # fmt: skip


def _fmt_recording(recording: dict[str, Any] | None) -> str:
    if not recording:
        return "off"
    parts = []
    rec = recording.get("recorder")
    if rec:
        lost = rec.get("dropped", 0) + rec.get("failed", 0)
        text = f"{rec.get('recordings', 0)} written to {rec.get('dir')}"
        text += f", {lost} LOST" if lost else ""
        parts.append(text + (f" (last {rec['last']})" if rec.get("last") else ""))
    live = recording.get("live_view")
    if live:
        parts.append(f"live view {live.get('url')}" + (" (token)" if live.get("token") else ""))
    return "; ".join(parts) or "off"


def _fmt_boot(boot: dict[str, Any]) -> str:
    """Per drive its boot phase (waiting for boot-up, configuring k of n, configured, refused)."""
    parts = []
    for side, info in boot.items():
        if isinstance(info, dict):
            times = info.get("configurations") or 0
            again = f", configured {times} times" if times > 1 else ""
            parts.append(f"{side} (node {info.get('node')}): {info.get('text')}{again}")
    return "; ".join(parts) or "-"


def _fmt_dead_man(setup: dict[str, Any]) -> str:
    """Per drive what stops it when the daemon dies, from the boot configuration."""
    parts = []
    for side, info in setup.items():
        if isinstance(info, dict):
            chain = " + external stop chain" if info.get("external_stop_chain") else ""
            boot = f"boot {info.get('boot_ms')} ms"
            parts.append(f"{side} (node {info.get('node')}): {info.get('dead_man')}{chain}, {boot}")
        else:
            parts.append(f"REFUSED {info}")
    return "; ".join(parts) or "-"


def _fmt_perception(perception: dict[str, Any] | None) -> str:
    if not perception:
        return "-"
    behind = perception_text(perception)
    latency = perception.get("latency_ms")
    counts = (f"{perception.get('processed', 0)} of {perception.get('frames', 0)} frames read, "
              f"{perception.get('dropped', 0)} dropped, last {'-' if latency is None else latency} ms, "
              f"load {perception.get('load_1m')}")  # fmt: skip
    return f"{behind}; {counts}" if behind else f"keeps up ({counts})"


def render(reply: dict[str, Any]) -> list[str]:
    """Human-readable status lines (one fact per line); what blocks a reset comes second."""
    causes = reply.get("causes") or []
    rates = reply.get("rates") or {}
    journal = reply.get("journal") or {}
    lines = [
        f"state:    {reply.get('state')}" + (f" ({reply['cause']})" if reply.get("cause") else ""),
        f"blocked:  {'; '.join(reply.get('why') or []) or '-'}",
        f"causes:   {', '.join(causes) if causes else '-'}",
        f"faults:   {', '.join(reply.get('faults') or []) or '-'}",
        f"command:  {reply.get('command', {}).get('action', '-')}",
        f"persons:  {_fmt_persons(reply.get('persons') or [])}",
        f"camera:   {_fmt_perception(reply.get('perception'))}",
        f"speed:    x{reply.get('speed_scale', 1.0)}",
        f"pose:     {_fmt_pose(reply.get('pose'))}",
        f"wheels:   {_fmt_wheels(reply.get('wheels'))}",
        f"drives:   {_SIMULATED if reply.get('simulated_drives') else ''}"
        f"{_fmt_drives(reply.get('drives') or {})}",
        f"boot:     {_fmt_boot(reply.get('drive_boot') or {})}",
        f"dead-man: {_fmt_dead_man(reply.get('drive_setup') or {})}",
        "rates:    " + (" ".join(f"{k}={v}" for k, v in rates.items()) or "-"),
        f"journal:  {'ok' if journal.get('healthy', True) else 'FAILING'} "
        f"(written={journal.get('written', 0)} lost={journal.get('lost', 0)}) {journal.get('path', '')}",
        f"reload:   {json.dumps(reply.get('last_reload')) if reply.get('last_reload') else '-'}",
        f"metrics:  {reply.get('metrics') or 'off'}",
        f"recorder: {_fmt_recording(reply.get('recording'))}",
        f"uptime:   {reply.get('uptime_s', 0)} s, pid {reply.get('pid')}",
    ]
    return lines


def _ask_waiting(args: argparse.Namespace) -> dict[str, Any] | int:
    """Ask, and while no daemon answers yet (``run &`` loads its models before it opens the
    socket) say so once and keep asking until ``--wait`` runs out."""
    path = socket_path(args)
    if path is None:
        return 2
    deadline = time.monotonic() + max(0.0, args.wait)
    said = False
    while True:
        try:
            reply = request(path, {"cmd": "status"}, args.timeout)
        except ControlSocketError as exc:
            if time.monotonic() >= deadline:
                why = " (no daemon started within --wait)" if said else ""
                print(f"status: {exc}{why}", file=sys.stderr)
                return 1
            if not said:
                print(f"status: no daemon answering on {path} yet; if it is starting (loading models), "
                      f"waiting up to {args.wait:g} s", file=sys.stderr)  # fmt: skip
                said = True
            time.sleep(_POLL_S)
            continue
        if reply.get("ok") and "rates" not in reply and time.monotonic() < deadline:
            if not said:  # the socket is up but the loop has not ticked yet (drives being configured)
                print("status: the daemon is still starting; waiting for its first tick", file=sys.stderr)
                said = True
            time.sleep(_POLL_S)
            continue
        return reply


def run(args: argparse.Namespace) -> int:
    reply = _ask_waiting(args)
    if isinstance(reply, int):
        return reply
    if not reply.get("ok"):
        print(f"status: {reply.get('error', 'refused')}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(reply, sort_keys=True))
    else:
        print("\n".join(render(reply)))
    return 0
