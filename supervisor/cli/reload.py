"""``gesture-supervisor reload``: make the running daemon re-read its config (as SIGHUP does).

The daemon validates the file first; a bad file is refused and the old config stays in force.
A good one is applied at a safe point (idle or e-stop), so the reply may say ``pending``.
"""

from __future__ import annotations

import argparse
import json
import sys

from supervisor.cli._control import add_socket_command, ask


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    add_socket_command(
        sub, "reload", "make the running daemon re-read and validate its config", run,
        {0: "applied, pending (at the next idle or e-stop) or unchanged",
         1: "refused (its errors listed; the old config stays in force), or no daemon on the socket",
         2: "bad arguments"},
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    reply = ask(args, "reload", 5.0)
    if isinstance(reply, int):
        return reply
    if args.json:
        print(json.dumps(reply, sort_keys=True))
        return 0 if reply.get("ok") else 1
    if not reply.get("ok"):
        print(f"reload {reply.get('outcome', 'failed')}: {reply.get('error', '')}".rstrip(), file=sys.stderr)
        for line in reply.get("errors") or []:
            print(f"  {line}", file=sys.stderr)
        return 1
    changed = ", ".join(reply.get("changed") or []) or "nothing"
    print(f"reload {reply.get('outcome')}: {changed}")
    return 0
