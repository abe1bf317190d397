"""``gesture-supervisor simulate SCENARIO.yaml [--config FILE]``: a scenario through the core.

Prints one JSON object per line (transitions, command changes, faults, resets) and a final
``summary``. Exit 0 when the scenario ran, 2 for a bad scenario or config (every error on stderr
with file, line and YAML path).
"""

from __future__ import annotations

import argparse
import json
import sys

from supervisor.cli._help import add_command
from supervisor.errors import ConfigError
from supervisor.files.config_file import load_config
from supervisor.files.scenario import load_scenario


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "simulate", "run a scenario file through the decision core (no bus, no daemon)",
        examples=[
            "gesture-supervisor simulate config/scenarios/demo.yaml",
            "gesture-supervisor simulate my_scenario.yaml --config my.yaml | grep transition",
        ],
        exit_codes={0: "the scenario ran", 2: "bad scenario or config (file:line: path: message)"},
    )  # fmt: skip
    parser.add_argument("scenario", metavar="SCENARIO.yaml", help="the scenario to run")
    parser.add_argument(
        "--config", metavar="FILE", default=None, help="configuration (default: config/default.yaml)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # the core pulls in `transitions`: imported when the command runs, not at CLI start
    from supervisor.simulation import run_scenario  # noqa: PLC0415

    try:
        scenario = load_scenario(args.scenario)
        cfg = load_config(
            args.config, overrides=scenario.config, overrides_origins=scenario.config_origins
        )
    except ConfigError as exc:
        for line in exc.errors:
            print(line, file=sys.stderr)
        return 2
    for record in run_scenario(scenario, cfg):
        sys.stdout.write(json.dumps(record) + "\n")
    sys.stdout.flush()
    return 0
