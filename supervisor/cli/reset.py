"""``gesture-supervisor reset``: an operator's deliberate reset request to the running daemon.

The daemon feeds it to the core as ``reset_requested`` for one tick, with the same conditions as
any reset (no active fault, nobody in the protective zone). A reset never restarts motion: at
best the state goes from ``estop`` to ``idle``.
"""

from __future__ import annotations

import argparse
import json
import sys

from supervisor.cli._control import add_socket_arguments, socket_path
from supervisor.runtime.control_socket import ControlSocketError, request


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser("reset", help="ask the running daemon to clear a latched e-stop")
    add_socket_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = socket_path(args)
    if path is None:
        return 2
    try:
        reply = request(path, {"cmd": "reset"}, args.timeout)
    except ControlSocketError as exc:
        print(f"reset: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(reply, sort_keys=True))
    if not reply.get("ok"):
        if not args.json:
            print(f"reset: {reply.get('error', 'refused')}", file=sys.stderr)
        return 1
    if not args.json:
        causes = ", ".join(reply.get("causes") or []) or "-"  # type: ignore[arg-type]
        result, before, after = reply.get("result"), reply.get("before"), reply.get("state")
        print(f"reset {result}: {before} -> {after} (causes: {causes})")
    return 0 if reply.get("result") == "accepted" else 1
