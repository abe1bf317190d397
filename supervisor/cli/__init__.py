"""Command line: ``gesture-supervisor COMMAND ...``.

Each command lives in its own module under ``supervisor.cli`` and exposes
``register(subparsers) -> None``; the parser it adds sets ``func(args) -> int`` as its default.
Modules are imported lazily by name so that, for example, ``simulate`` never imports mediapipe.
Exit codes: 0 ok, 1 runtime failure, 2 bad input (config, scenario, source, model, arguments).
A :class:`~supervisor.errors.SupervisorError` a command lets through is printed as one line;
any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from supervisor.errors import ConfigError, ModelError, SourceError, SupervisorError

EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
_BAD_INPUT = (ConfigError, SourceError, ModelError)

# command name -> module under supervisor.cli (add a line here for a new command)
COMMANDS: dict[str, str] = {
    "check-config": "check_config",
    "simulate": "simulate",
    "explain": "explain",
    "status": "status",
    "reset": "reset",
    "reload": "reload",
    "journal": "journal",
    "record": "record",
    "incidents": "incidents",
    "models": "models",
    "detect": "detect",
    "bench": "bench",
    "evaluate": "evaluate",
    "replay": "replay",
    "run": "run",
    "demo": "demo",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gesture-supervisor",
        description="Safety-supervised gesture controller for a robot base.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_name in dict.fromkeys(COMMANDS.values()):
        importlib.import_module(f"supervisor.cli.{module_name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except SupervisorError as exc:  # one a command did not report itself: one line, no traceback
        print(f"gesture-supervisor {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT if isinstance(exc, _BAD_INPUT) else EXIT_FAILURE
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader went away (`journal | head`): end quietly; stdout to /dev/null so that
        # flushing it at exit does not raise again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
