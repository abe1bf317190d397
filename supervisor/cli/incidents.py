"""``gesture-supervisor incidents list|show|export``: the incident recorder's MCAP files.

Reads the files directly (no daemon needed): the directory is ``DIR``, else ``recorder.dir`` of
``--config`` (null: beside the journal in the state directory). ``NAME`` is a file in it, its
name without ``.mcap``, a unique beginning or part of it (``estop``), or ``last``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from supervisor.cli._control import add_config_arguments
from supervisor.cli._help import add_command
from supervisor.errors import ConfigError, SourceError
from supervisor.files.config_file import load_config
from supervisor.recording import topics
from supervisor.recording.store import SUFFIX, RecordingSummary, messages, recordings, summarize

_TIMELINE_KINDS = ("transition", "fault", "fault_cleared", "reset")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "incidents", "list, summarise and export the incident recordings (MCAP, no daemon needed)",
        examples=[
            "gesture-supervisor incidents list",
            "gesture-supervisor incidents list recordings/ --json",
            "gesture-supervisor incidents show last --sheet last.png",
            "gesture-supervisor incidents export incident-20261223T2231 out/",
        ],
        exit_codes={0: "done (list: also when there is none)", 1: "a file could not be read or written",
                    2: "no such recording, or bad config"},
        notes="Open a recording in Foxglove (File > Open local file) or with the mcap CLI (mcap info FILE).",
    )  # fmt: skip
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    listing = actions.add_parser("list", help="one line per recording, oldest first")
    listing.add_argument("dir", nargs="?", type=Path, help="recordings directory (default: recorder.dir)")
    listing.add_argument("--json", action="store_true", help="a JSON array, one object per recording")
    add_config_arguments(listing)
    show = actions.add_parser("show", help="a text summary and a PNG contact sheet of the frames")
    show.add_argument("name", help="file, name, unique beginning of a name, or last")
    show.add_argument("--dir", type=Path, default=None, help="recordings directory (default: recorder.dir)")
    show.add_argument("--sheet", type=Path, default=None, metavar="PNG",
                      help="where the contact sheet goes (default: NAME.png here)")  # fmt: skip
    show.add_argument("--json", action="store_true", help="the summary as JSON")
    add_config_arguments(show)
    export = actions.add_parser("export", help="the frames as JPEG files and every message as JSON lines")
    export.add_argument("name", help="file, name, unique beginning of a name, or last")
    export.add_argument("out", type=Path, help="output directory (created)")
    export.add_argument("--dir", type=Path, default=None, help="recordings directory (default: recorder.dir)")
    add_config_arguments(export)
    parser.set_defaults(func=run)


def _directory(args: argparse.Namespace, given: Path | None) -> Path | None:
    if given is not None:
        return given
    from supervisor.daemon.paths import incidents_dir  # noqa: PLC0415

    try:
        cfg = load_config(args.config)
    except ConfigError as exc:
        for line in exc.errors:
            print(line, file=sys.stderr)
        return None
    return incidents_dir(cfg.recorder)


def _find(directory: Path, name: str) -> Path:
    path = Path(name)
    if path.suffix == SUFFIX and path.is_file():
        return path
    files = recordings(directory)
    if name == "last" and files:
        return files[-1]
    exact = [p for p in files if name in (p.stem, p.name)]
    found = exact or [p for p in files if p.stem.startswith(name)] or [p for p in files if name in p.stem]
    if len(found) == 1:
        return found[0]
    if not found:
        raise SourceError(f"no recording {name!r} in {directory} ({len(files)} there; incidents list)")
    raise SourceError(f"{name!r} names {len(found)} recordings in {directory}; give more of the name")


def run(args: argparse.Namespace) -> int:
    given = args.dir
    directory = _directory(args, given)
    if directory is None:
        return 2
    if args.action == "list":
        return _list(directory, as_json=args.json)
    path = _find(directory, args.name)
    if args.action == "show":
        return _show(path, args.sheet or Path(f"{path.stem}.png"), as_json=args.json)
    return _export(path, args.out)


def _list(directory: Path, *, as_json: bool) -> int:
    summaries: list[RecordingSummary] = []
    unreadable = 0
    for path in recordings(directory):
        try:
            summaries.append(summarize(path))
        except SourceError as exc:
            unreadable += 1
            print(f"incidents: {exc}", file=sys.stderr)
    if as_json:
        print(json.dumps([s.as_dict() for s in summaries], indent=1))
        return 1 if unreadable else 0
    if not summaries:
        print(f"no recordings in {directory}")
        return 1 if unreadable else 0
    for s in summaries:
        print(f"{s.name}  {s.incident.get('trigger', '?'):<7} {s.incident.get('cause', '?'):<26} "
              f"{s.duration_s:5.1f} s  {s.messages:6d} messages  "
              f"{s.channels.get(topics.IMAGE, 0):4d} frames  "
              f"{s.size_bytes / 1024:7.0f} KiB")  # fmt: skip
    total = sum(s.size_bytes for s in summaries)
    print(f"{len(summaries)} recording(s), {total / 2**20:.1f} MiB in {directory}")
    return 1 if unreadable else 0


def _iso(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, UTC).isoformat(timespec="milliseconds")


def _timeline(path: Path, start_ns: int) -> tuple[list[str], dict[str, Any] | None]:
    lines: list[str] = []
    last_state: str | None = None
    final: dict[str, Any] | None = None
    gestures: Counter[str] = Counter()
    for topic, ns, payload in messages(path, [topics.EVENTS, topics.STATE, topics.EVIDENCE]):
        rel = (ns - start_ns) / 1e9
        if topic == topics.EVENTS and payload.get("kind") in _TIMELINE_KINDS:
            rest = {k: v for k, v in payload.items() if k not in ("t", "kind")}
            fields = " ".join(f"{k}={v}" for k, v in rest.items())
            lines.append(f"  {rel:7.3f} s  {payload['kind']:<13} {fields}")
        elif topic == topics.STATE:
            final = payload
            last_state = payload.get("state", last_state)
        elif topic == topics.EVIDENCE and payload.get("hand"):
            gestures[payload["hand"]["gesture"]] += 1
    if gestures:
        seen = ", ".join(f"{g} x{n}" for g, n in gestures.most_common())
        lines.append(f"  gestures in the evidence (samples): {seen}")
    return lines, final


def _show(path: Path, sheet: Path, *, as_json: bool) -> int:
    from supervisor.recording.contact_sheet import contact_sheet  # noqa: PLC0415

    summary = summarize(path)
    incident = summary.incident
    events, final = _timeline(path, summary.start_ns)
    frames = contact_sheet(path, sheet, event_t=incident.get("t"))
    if as_json:
        print(json.dumps({**summary.as_dict(), "events": events, "final_state": final,
                          "sheet": str(sheet) if frames else None, "sheet_frames": frames},
                         indent=1))  # fmt: skip
        return 0
    when = incident.get("wall_time")
    print(f"{summary.name}: {incident.get('trigger')} ({incident.get('cause')}) at {when}")
    print(f"  {summary.duration_s:.1f} s from {_iso(summary.start_ns)} to {_iso(summary.end_ns)}, "
          f"{summary.messages} messages, {summary.size_bytes / 1024:.0f} KiB; triggers: "
          f"{', '.join(incident.get('causes', []))}")  # fmt: skip
    for topic, count in sorted(summary.channels.items()):
        print(f"  {topic:<22} {count:6d}  {summary.schemas.get(topic, '')}")
    print("timeline (seconds from the first message):")
    print("\n".join(events) if events else "  (no transitions, faults or resets)")
    if final is not None:
        cmd = final.get("command", {})
        print(f"last state: {final.get('state')} (causes: {', '.join(final.get('causes') or []) or '-'}), "
              f"command {cmd.get('action')} {cmd.get('linear_mps', 0):+.2f} m/s "
              f"{cmd.get('angular_radps', 0):+.2f} rad/s")
    if frames:
        print(f"contact sheet: {sheet} ({frames} annotated frames around the event)")
    else:
        print("contact sheet: none (no camera frames in this recording: a scenario or evidence-log source)")
    return 0


def _export(path: Path, out: Path) -> int:
    frames_dir = out / "frames"
    try:
        frames_dir.mkdir(parents=True, exist_ok=True)
        count = frames = 0
        with open(out / "messages.jsonl", "w", encoding="utf-8") as handle:
            for topic, ns, payload in messages(path):
                record: dict[str, Any] = {"topic": topic, "log_time_ns": ns}
                if topic == topics.IMAGE:
                    name = f"{frames:05d}.jpg"
                    (frames_dir / name).write_bytes(payload)
                    record["file"] = f"frames/{name}"
                    frames += 1
                elif isinstance(payload, bytes):
                    record["protobuf_hex"] = payload.hex()
                else:
                    record["message"] = payload
                handle.write(json.dumps(record) + "\n")
                count += 1
    except OSError as exc:
        print(f"incidents export: cannot write {out}: {exc}", file=sys.stderr)
        return 1
    print(f"exported {count} messages to {out / 'messages.jsonl'} and {frames} frames to {frames_dir}")
    return 0
