"""``gesture-supervisor check-config FILE [--show]``: validate a configuration file.

Prints one summary line (and one ``ACKNOWLEDGED`` line per acknowledgement in force) and exits
0, or prints every error (``FILE:LINE: path: message``) on stderr and exits 2. Never a traceback
for a bad file. The checks are the ones ``run`` and a reload make
(:func:`~supervisor.daemon.config_checks.load_checked_config`), the safety envelope among them.
``--bench JSON`` (a ``bench --json`` report) refuses a latency term tighter than measured, and
computes the envelope with the measured p99. ``--show`` prints the map in force instead: every
gesture's action, hold time and minimum confidence, every pointing direction's twist or
``disabled``, the zone distances with the terms they are computed from, each value with where it
comes from (``FILE:LINE``, or ``default`` when the file does not set it); then the safety
envelope table (hazard, chain, worst-case time and distance, bound, margin).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from supervisor.actuation.eds import eds_path
from supervisor.cli._help import add_command
from supervisor.config.document import Loc, Origins, format_loc
from supervisor.config.safety_design import acknowledged
from supervisor.config.schema import SupervisorConfig
from supervisor.errors import ConfigError, SourceError
from supervisor.files.yaml_reader import display_path, load_yaml_with_lines
from supervisor.vocabulary import Direction, Gesture, GestureAction


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "check-config", "validate a configuration file (exit 0 valid, 2 invalid)",
        examples=[
            "gesture-supervisor check-config /etc/gesture-supervisor/config.yaml",
            "gesture-supervisor check-config my.yaml --show     # the gesture map and zones in force",
        ],
        exit_codes={0: "valid", 2: "invalid: every error as FILE:LINE: path: message on stderr"},
    )  # fmt: skip
    parser.add_argument("file", metavar="FILE", help="the YAML configuration to check")
    parser.add_argument(
        "--bench", metavar="JSON", type=Path, default=None,
        help="a `bench --json` report: refuse a latency budget tighter than it measured; the envelope "
        "uses the measured p99",
    )
    parser.add_argument(
        "--show", action="store_true",
        help="print the gesture map, pointing twists and zones in force, each with where it comes from, "
        "and the safety envelope",
    )  # fmt: skip
    parser.add_argument(
        "--unit-drop-in", action="store_true",
        help="print the systemd drop-in that lets the shipped unit carry this config's ROS 2 traffic",
    )  # fmt: skip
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
    zones = separation_distances(cfg.proximity, cfg.can.limits)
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
    from supervisor.actuation.drive_setup import (  # noqa: PLC0415
        check_identity,
        dead_man,
        load_od,
        static_errors,
    )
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
            f"{side} drive (node {node_id}): EDS {display_path(eds_path(setup))}, "
            f"dead-man {dead_man(setup, od).describe()}{chain}"
        )
        lines += [f"  note: {note}" for note in check_identity(setup, od).notes]
        where: Loc = ("can", f"{side}_drive")
        errors += [(where, f"node {node_id}: {e}") for e in static_errors(can, setup, node_id, od)]
    return lines, errors


def show(cfg: SupervisorConfig, origins: Origins) -> list[str]:
    """The map in force, one fact per line, each value followed by its origin."""
    from supervisor.core.zones import separation_distances  # noqa: PLC0415

    def origin(*loc: str) -> str:
        hit = origins.get(loc)
        return f"{hit[0]}:{hit[1]}" if hit else "default"

    def block_origin(loc: tuple[str, ...], keys: tuple[str, ...]) -> str:
        """``FILE:LINE`` of the block, naming the keys it leaves to their default."""
        defaulted = [key for key in keys if (*loc, key) not in origins]
        if len(defaulted) == len(keys):
            return "default"
        return origin(*loc) + (f"; default {', '.join(defaulted)}" if defaulted else "")

    lines = ["gestures (gestures.*): action, hold, minimum confidence"]
    for gesture in Gesture:
        binding = cfg.gestures.binding(gesture)
        if binding is None:
            continue
        g = gesture.value
        hold = "at once" if binding.hold_s == 0 else f"hold {binding.hold_s:g} s"
        where = block_origin(("gestures", g), ("action", "hold_s", "min_confidence"))
        conf = f"confidence >= {binding.min_confidence:<4g}"
        lines.append(f"  {g:<10} {binding.action.value:<9} {hold:<10} {conf} [{where}]")
    lines.append("pointing directions (gestures.pointing.directions.*): body twist")
    for direction in Direction:
        twist = cfg.gestures.pointing.directions.get(direction, "disabled")
        text = "disabled" if isinstance(twist, str) else f"{twist.linear:+.2f} m/s {twist.angular:+.2f} rad/s"
        where = origin("gestures", "pointing", "directions", direction.value)
        lines.append(f"  {direction.value:<2} {text} [{where}]")
    zones = separation_distances(cfg.proximity, cfg.can.limits)
    prox = cfg.proximity
    lines.append(f"zones (proximity.*): mode {prox.mode.value} [{origin('proximity', 'mode')}]")
    if zones.terms is None or zones.ssm is None:
        protective = origin("proximity", "protective_distance_m")
        warning = origin("proximity", "warning_distance_m")
        lines.append(f"  protective {zones.protective_m:.2f} m [{protective}]")
        lines.append(f"  warning    {zones.warning_m:.2f} m [{warning}]")
        lines.append(
            f"  speed scale {zones.min_speed_scale:g} at the protective distance, 1.0 from the warning one "
            f"[{origin('proximity', 'min_speed_scale')}]"
        )
        return lines
    t, sep, ssm = zones.terms, prox.separation, zones.ssm
    lines.append(f"  protective {zones.protective_m:.2f} m = Sp(0) = human speed x Tr + C + Zd + Zr "
                 "(ISO/TS 15066 SSM: inside it no motion, a protective stop)")  # fmt: skip
    lines.append(f"  full speed from {zones.full_speed_m:.2f} m = Sp(v max) = Sh + Sr + Ss + C + Zd + Zr; "
                 "between the two the speed is the largest v whose Sp(v) fits the separation")  # fmt: skip
    lines.append(
        f"    Sh {t.human_m:.2f} = human speed x (Tr + Ts); Sr {t.robot_reaction_m:.2f} = robot speed"
        f" x Tr; Ss {t.robot_stopping_m:.2f} = speed^2 / (2 decel)"
    )
    lines.append(f"    Tr {t.reaction_time_s:.3f} s = pipeline latency + control period + bus latency; "
                 f"Ts {t.stopping_time_s:.3f} s = speed / decel, decel {ssm.deceleration_mps2:g} m/s² = "
                 "min(robot_deceleration_mps2, can.limits.stop_deceleration_mps2)")  # fmt: skip
    for name in type(sep).model_fields:
        where = origin("proximity", "separation", name)
        lines.append(f"    separation.{name} = {getattr(sep, name):g} [{where}]")
    speeds = ", ".join(f"{d:g} m: {ssm.allowed_speed(d):.2f} m/s" for d in (1.5, 2.0, 3.0))
    lines.append(f"    allowed speed (separation as measured, less 2 sigma beyond Zd): {speeds}")
    margin = origin("proximity", "warning_margin_m")
    lines.append(f"  warning    {zones.warning_m:.2f} m = full speed + warning_margin_m "
                 f"{prox.warning_margin_m:g} [{margin}]")  # fmt: skip
    return lines


def _refuse(file: Path, refusals: Sequence[tuple[Loc, str]]) -> int:
    """Each refusal as ``FILE:LINE: path: message`` at the deepest key of the path the file has."""
    key_lines = load_yaml_with_lines(file).lines
    for loc, message in refusals:
        at = next((key_lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in key_lines), 1)
        print(f"{display_path(file)}:{at}: {format_loc(loc)}: {message}", file=sys.stderr)
    print(f"{display_path(file)}: {len(refusals)} error(s)", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    # the one validation path of run and reload too; imported here so the CLI starts fast
    from supervisor.daemon.config_checks import envelope_of, load_checked_config  # noqa: PLC0415

    try:
        cfg = load_checked_config(args.file)
    except ConfigError as exc:
        for line in exc.errors:
            print(line, file=sys.stderr)
        print(f"{display_path(args.file)}: {len(exc.errors)} error(s)", file=sys.stderr)
        return 2
    drives, refusals = drive_lines(cfg)
    if refusals:  # the daemon would start latched on drive_config with this file
        return _refuse(args.file, refusals)
    from supervisor.runtime.unit_needs import drop_in, unit_needs  # noqa: PLC0415

    needs = unit_needs(cfg.ros2)
    if args.unit_drop_in:
        already = "# the shipped unit allows this config's traffic as it is"
        print(drop_in(needs) if needs is not None else already)
        return 0
    measured = None
    if args.bench is not None:
        from supervisor.cli.latency_budget import budget_problems, measured_latency_s  # noqa: PLC0415

        try:
            over = budget_problems(cfg, args.bench)
            measured = measured_latency_s(args.bench)
        except SourceError as exc:
            print(exc, file=sys.stderr)
            return 2
        if over:
            return _refuse(args.file, over)
        over = envelope_of(cfg, measured).problems()
        if over:  # within budget, and still the measured latency breaks a bound
            return _refuse(args.file, over)
    if args.show:
        print(f"{display_path(args.file)}: OK; in force:")
        print("\n".join(show(cfg, load_yaml_with_lines(args.file).origins())))
        print("drives (can.*):")
        for line in drives:
            print(f"  {line}")
        print("\n".join(envelope_of(cfg, measured).table()))
        return 0
    print(f"{display_path(args.file)}: OK: {summary(cfg)}")
    for line in drives:
        print(f"  {line}")
    for line in acknowledged(cfg):
        print(f"{display_path(args.file)}: ACKNOWLEDGED {line}")
    if needs is not None:
        print(f"{display_path(args.file)}: {needs.summary()}")
    if args.bench is not None:
        print(f"{display_path(args.file)}: latency budget covers {args.bench}")
    return 0
