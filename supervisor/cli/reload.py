"""``gesture-supervisor reload``: make the running daemon re-read its config (as SIGHUP does).

The daemon validates the file first; a bad file is refused and the old config stays in force.
A good one is applied at a safe point (idle or e-stop), so the reply may say ``pending``.
"""

from __future__ import annotations

import argparse
import json
import sys

from supervisor.cli._control import add_socket_arguments, socket_path
from supervisor.runtime.control_socket import ControlSocketError, request


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser("reload", help="make the running daemon re-read and validate its config")
    add_socket_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = socket_path(args)
    if path is None:
        return 2
    try:
        reply = request(path, {"cmd": "reload"}, args.timeout + 5.0)
    except ControlSocketError as exc:
        print(f"reload: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(reply, sort_keys=True))
        return 0 if reply.get("ok") else 1
    if not reply.get("ok"):
        print(f"reload {reply.get('outcome', 'failed')}: {reply.get('error', '')}".rstrip(), file=sys.stderr)
        for line in reply.get("errors") or []:  # type: ignore[attr-defined]
            print(f"  {line}", file=sys.stderr)
        return 1
    changed = ", ".join(reply.get("changed") or []) or "nothing"  # type: ignore[arg-type]
    print(f"reload {reply.get('outcome')}: {changed}")
    return 0
