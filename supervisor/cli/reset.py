"""``gesture-supervisor reset``: an operator's deliberate reset request to the running daemon.

The daemon feeds it to the core as ``reset_requested`` for one tick, with the same conditions as
any reset (no active fault, nobody in the protective zone). A reset never restarts motion: at
best the state goes from ``estop`` to ``idle``.
"""

from __future__ import annotations

import argparse

from supervisor.cli._control import add_socket_command, ask_accepted


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    add_socket_command(
        sub, "reset", "ask the running daemon to clear a latched e-stop", run,
        {0: "accepted: estop -> idle", 1: "refused (the reply says why), or no daemon on the socket",
         2: "bad config or arguments"},
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    reply = ask_accepted(args, "reset")
    if isinstance(reply, int):
        return reply
    if not args.json:
        causes = ", ".join(reply.get("causes") or []) or "-"
        result, before, after = reply.get("result"), reply.get("before"), reply.get("state")
        why = reply.get("why") or []
        if result == "refused" and why:  # what blocks it first, then what else is latched
            print(f"reset refused: blocked by {'; '.join(why)} ({before} -> {after}; latched: {causes})")
        else:
            print(f"reset {result}: {before} -> {after} (causes: {causes})")
    return 0 if reply.get("result") == "accepted" else 1
