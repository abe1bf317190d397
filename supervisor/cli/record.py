"""``gesture-supervisor record``: ask the running daemon to record the last seconds now.

The incident recorder writes its buffer (``recorder.buffer_s``) and the next ``recorder.after_s``
seconds to one MCAP file, as it does on an e-stop; ``incidents list`` shows it.
"""

from __future__ import annotations

import argparse

from supervisor.cli._control import add_socket_command, ask_accepted


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    add_socket_command(
        sub, "record", "ask the running daemon to record the last seconds as an incident (MCAP)", run,
        {0: "the recording is on its way", 1: "the recorder is off, or no daemon on the socket",
         2: "bad config or arguments"},
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    reply = ask_accepted(args, "record")
    if isinstance(reply, int):
        return reply
    if not args.json:
        print(f"recording {reply.get('recording')} into {reply.get('dir')} "
              "(gesture-supervisor incidents list shows it)")  # fmt: skip
    return 0
