"""Shared plumbing of the commands that talk to a running daemon (status, reset, reload, journal).

Setup-path only. Finds the socket or journal the daemon uses: an explicit ``--socket`` / ``--dir``
wins, else the ``daemon:`` section of ``--config`` (default: the reference config).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from supervisor.cli._help import add_command
from supervisor.config.daemon import DaemonConfig
from supervisor.daemon.control_socket import request
from supervisor.daemon.paths import socket_candidates
from supervisor.errors import ConfigError, ControlSocketError
from supervisor.files.config_file import load_daemon_section


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config FILE``: the daemon's config file (for its socket path and journal directory)."""
    parser.add_argument(
        "--config", type=Path, default=None, metavar="FILE",
        help="the daemon's config file (default: config/default.yaml)",
    )


def add_socket_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config`` plus ``--socket PATH`` and ``--timeout``."""
    add_config_arguments(parser)
    parser.add_argument("--socket", type=Path, default=None, metavar="PATH", help="control socket path")
    parser.add_argument("--timeout", type=float, default=5.0, metavar="S", help="reply timeout (s)")
    parser.add_argument("--json", action="store_true", help="print the daemon's reply as JSON")


def daemon_config(args: argparse.Namespace) -> DaemonConfig | None:
    """The ``daemon:`` section of ``--config`` (only that section is validated), or ``None``
    after printing its errors."""
    try:
        return load_daemon_section(args.config)
    except ConfigError as exc:
        for line in exc.errors:
            print(line, file=sys.stderr)
        return None


def socket_path(args: argparse.Namespace) -> Path | None:
    """The control socket to use: ``--socket``, else the first existing candidate of the config."""
    if args.socket is not None:
        return Path(args.socket)
    cfg = daemon_config(args)
    if cfg is None:
        return None
    candidates = socket_candidates(cfg.socket)
    return next((p for p in candidates if p.exists()), candidates[0])


def add_socket_command(
    sub: argparse._SubParsersAction[argparse.ArgumentParser],
    name: str,
    help_text: str,
    func: Callable[[argparse.Namespace], int],
    exit_codes: dict[int, str],
) -> None:
    """Register a command that talks to the daemon over its control socket."""
    parser = add_command(
        sub, name, help_text,
        examples=[
            f"gesture-supervisor {name}                                  # the default config's socket",
            f"gesture-supervisor {name} --config /etc/gesture-supervisor/config.yaml",
            f"gesture-supervisor {name} --socket /run/gesture-supervisor/control.sock --json",
        ],
        exit_codes=exit_codes,
    )  # fmt: skip
    add_socket_arguments(parser)
    parser.set_defaults(func=func)


def ask(args: argparse.Namespace, cmd: str, extra_timeout_s: float = 0.0) -> dict[str, Any] | int:
    """Send ``cmd`` to the daemon; its reply, or an exit code after printing why there is none."""
    path = socket_path(args)
    if path is None:
        return 2
    try:
        return request(path, {"cmd": cmd}, args.timeout + extra_timeout_s)
    except ControlSocketError as exc:
        print(f"{cmd}: {exc}", file=sys.stderr)
        return 1


def ask_accepted(args: argparse.Namespace, cmd: str) -> dict[str, Any] | int:
    """``ask``, with the reply printed under ``--json`` and a refusal said on stderr (exit 1)."""
    reply = ask(args, cmd)
    if isinstance(reply, int):
        return reply
    if args.json:
        print(json.dumps(reply, sort_keys=True))
    if not reply.get("ok"):
        if not args.json:
            print(f"{cmd}: {reply.get('error', 'refused')}", file=sys.stderr)
        return 1
    return reply
