"""Helpers shared by the perception commands (``detect``, ``replay``, ``models``)."""

from __future__ import annotations

import argparse
import sys

from supervisor.config.schema import SupervisorConfig
from supervisor.errors import ConfigError
from supervisor.files.config_file import load_config


def add_config_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", metavar="FILE", default=None, help="configuration file (default: config/default.yaml)"
    )


def load_cli_config(args: argparse.Namespace, command: str) -> SupervisorConfig | None:
    """The validated config, or ``None`` after printing every error (exit code 2)."""
    try:
        return load_config(args.config)
    except ConfigError as exc:
        for line in exc.errors or [str(exc)]:
            print(f"{command}: {line}", file=sys.stderr)
        return None
