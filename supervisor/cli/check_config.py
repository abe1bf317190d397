"""``gesture-supervisor check-config FILE``: validate a configuration file.

Prints one summary line and exits 0, or prints every error (``FILE:LINE: path: message``) on
stderr and exits 2. Never a traceback for a bad file. ``--bench JSON`` (a ``bench --json``
report) adds a warning, still exit 0, for each latency term tighter than measured.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from supervisor.config.loader import load_config
from supervisor.config.schema import SupervisorConfig
from supervisor.config.yaml_lines import Loc, display_path, format_loc, load_yaml_with_lines
from supervisor.errors import ConfigError, SourceError
from supervisor.vocabulary import Gesture, GestureAction


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "check-config", help="validate a configuration file (exit 0 valid, 2 invalid)"
    )
    parser.add_argument("file", metavar="FILE", help="the YAML configuration to check")
    parser.add_argument(
        "--bench", metavar="JSON", type=Path, default=None,
        help="a `bench --json` report: warn when the latency budget is tighter than it measured",
    )
    parser.set_defaults(func=run)


def summary(cfg: SupervisorConfig) -> str:
    """One line: the gesture map, the key timeouts and the resolved zone distances."""
    # the proximity module computes the zones; imported here so the CLI starts fast
    from supervisor.core.zones import separation_distances  # noqa: PLC0415

    mapped = [
        f"{g.value}={b.action.value}"
        for g in Gesture
        if (b := cfg.gestures.binding(g)) is not None and b.action is not GestureAction.NONE
    ]
    enabled = sum(1 for twist in cfg.gestures.pointing.directions.values() if twist != "disabled")
    zones = separation_distances(cfg.proximity)
    ctl = cfg.control
    return (
        f"gestures {', '.join(mapped)} ({enabled}/8 directions enabled); "
        f"hand lost {ctl.hand_lost_timeout_s} s, max duration {ctl.max_duration_s} s, "
        f"stale evidence {ctl.evidence_stale_timeout_s} s at {ctl.rate_hz:g} Hz; "
        f"zones: {zones.describe()}"
    )


def drive_lines(cfg: SupervisorConfig) -> tuple[list[str], list[tuple[Loc, str]]]:
    """Per drive: its EDS and dead-man (what stops it when the supervisor dies), and what refuses
    it (YAML path, message)."""
    # reads the EDS files (canopen): imported here so the CLI starts fast
    from supervisor.actuation.drive_setup import dead_man, load_od, static_errors  # noqa: PLC0415
    from supervisor.errors import DriveConfigError  # noqa: PLC0415

    lines: list[str] = []
    errors: list[tuple[Loc, str]] = []
    can = cfg.can
    drives = (("left", can.left_node_id, can.left_drive), ("right", can.right_node_id, can.right_drive))
    for side, node_id, setup in drives:
        try:
            od = load_od(setup, node_id)
        except DriveConfigError as exc:
            errors.append((("can", f"{side}_drive", "eds"), str(exc)))
            continue
        chain = "; external stop chain declared (external_stop_chain: true)" * setup.external_stop_chain
        lines.append(
            f"{side} drive (node {node_id}): EDS {display_path(setup.eds_path())}, "
            f"dead-man {dead_man(setup, od).describe()}{chain}"
        )
        where: Loc = ("can", f"{side}_drive")
        errors += [(where, f"node {node_id}: {e}") for e in static_errors(can, setup, node_id, od)]
    return lines, errors


def run(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.file)
    except ConfigError as exc:
        for line in exc.errors:
            print(line, file=sys.stderr)
        print(f"{display_path(args.file)}: {len(exc.errors)} error(s)", file=sys.stderr)
        return 2
    drives, refusals = drive_lines(cfg)
    if refusals:  # the daemon would start latched on drive_config with this file
        key_lines = load_yaml_with_lines(args.file).lines
        for loc, message in refusals:  # at the deepest key of the path the file has
            at = next((key_lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in key_lines), 1)
            print(f"{display_path(args.file)}:{at}: {format_loc(loc)}: {message}", file=sys.stderr)
        print(f"{display_path(args.file)}: {len(refusals)} error(s)", file=sys.stderr)
        return 2
    print(f"{display_path(args.file)}: OK: {summary(cfg)}")
    for line in drives:
        print(f"  {line}")
    if args.bench is not None:
        from supervisor.cli.latency_budget import budget_warnings  # noqa: PLC0415

        try:
            warnings = budget_warnings(cfg, args.bench)
        except SourceError as exc:
            print(exc, file=sys.stderr)
            return 2
        for line in warnings:
            print(f"{display_path(args.file)}: warning: {line}", file=sys.stderr)
        if not warnings:
            print(f"{display_path(args.file)}: latency budget covers {args.bench}")
    return 0
