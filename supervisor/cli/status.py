"""``gesture-supervisor status``: state, cause, persons, drives and rates of the running daemon."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from supervisor.cli._control import add_socket_command, ask


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    add_socket_command(
        sub, "status", "show the running daemon's state (over its control socket)", run,
        {0: "the daemon answered", 1: "no daemon on the socket, or it refused", 2: "bad config or arguments"},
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


def render(reply: dict[str, Any]) -> list[str]:
    """Human-readable status lines (one fact per line)."""
    causes = reply.get("causes") or []
    rates = reply.get("rates") or {}
    journal = reply.get("journal") or {}
    lines = [
        f"state:    {reply.get('state')}" + (f" ({reply['cause']})" if reply.get("cause") else ""),
        f"causes:   {', '.join(causes) if causes else '-'}",
        f"faults:   {', '.join(reply.get('faults') or []) or '-'}",
        f"command:  {reply.get('command', {}).get('action', '-')}",
        f"persons:  {_fmt_persons(reply.get('persons') or [])}",
        f"speed:    x{reply.get('speed_scale', 1.0)}",
        f"drives:   {_fmt_drives(reply.get('drives') or {})}",
        f"dead-man: {_fmt_dead_man(reply.get('drive_setup') or {})}",
        "rates:    " + (" ".join(f"{k}={v}" for k, v in rates.items()) or "-"),
        f"journal:  {'ok' if journal.get('healthy', True) else 'FAILING'} "
        f"(written={journal.get('written', 0)} lost={journal.get('lost', 0)}) {journal.get('path', '')}",
        f"reload:   {json.dumps(reply.get('last_reload')) if reply.get('last_reload') else '-'}",
        f"metrics:  {reply.get('metrics') or 'off'}",
        f"uptime:   {reply.get('uptime_s', 0)} s, pid {reply.get('pid')}",
    ]
    return lines


def run(args: argparse.Namespace) -> int:
    reply = ask(args, "status")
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
