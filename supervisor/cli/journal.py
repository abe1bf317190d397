"""``gesture-supervisor journal``: print and filter the daemon's event journal.

Reads the journal files directly (no daemon needed): ``--since`` takes an ISO time
(``2026-05-01T12:00``, UTC unless it says otherwise) or an age (``90s``, ``10m``, ``2h``, ``1d``);
``--kind`` may repeat; ``--follow`` keeps printing new records, across rotations.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from supervisor.cli._control import add_config_arguments, daemon_config
from supervisor.cli._help import add_command
from supervisor.daemon.paths import journal_dir
from supervisor.files.journal import (
    JOURNAL_FILE,
    MAX_LINE_BYTES,
    RECORD_KINDS,
    ReadStats,
    journal_files,
    matches,
    parse_lines,
    parse_ts,
    records_of,
)
from supervisor.files.json_lines import bounded_lines, open_regular

_AGE = re.compile(r"^(\d+(?:\.\d+)?)([smhd])$")
_UNIT_S = {"s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0}
_META = ("ts", "seq", "t", "kind")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    width = max(map(len, RECORD_KINDS))
    parser = add_command(
        sub, "journal", "print and filter the daemon's event journal (reads the files, no daemon needed)",
        examples=[
            "gesture-supervisor journal --since 10m --kind transition --kind fault",
            "gesture-supervisor journal --config /etc/gesture-supervisor/config.yaml --follow",
            "gesture-supervisor journal --dir /var/lib/gesture-supervisor/journal --json | head",
        ],
        exit_codes={0: "printed (also when nothing matched)", 1: "no journal directory, or unreadable",
                    2: "bad --since, unknown --kind, or bad config"},
        notes="record kinds (--kind):\n" + "\n".join(f"  {k:<{width}}  {v}" for k, v in RECORD_KINDS.items()),
    )  # fmt: skip
    add_config_arguments(parser)
    parser.add_argument("--dir", type=Path, default=None, help="journal directory (overrides --config)")
    parser.add_argument("--since", default=None, help="ISO time or age like 10m, 2h, 1d")
    parser.add_argument(
        "--kind", action="append", default=None, choices=list(RECORD_KINDS), metavar="KIND",
        help="only this kind (repeatable; the kinds are listed below)",
    )  # fmt: skip
    parser.add_argument("--follow", "-f", action="store_true", help="keep printing new records")
    parser.add_argument("--json", action="store_true", help="print records as JSON lines")
    parser.set_defaults(func=run)


def parse_since(text: str, now: float) -> float:
    """``--since`` → epoch seconds.

    Raises:
        ValueError: neither an age nor an ISO time.
    """
    age = _AGE.match(text.strip())
    if age:
        return now - float(age.group(1)) * _UNIT_S[age.group(2)]
    try:
        return parse_ts(text.strip())
    except ValueError:
        raise ValueError(f"--since: '{text}' is neither an age (90s, 10m, 2h, 1d) nor an ISO time") from None


def format_record(entry: dict[str, object]) -> str:
    """One human line: time, kind, then the record's own fields as key=value."""
    fields = " ".join(
        f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in entry.items() if k not in _META
    )
    return f"{entry.get('ts', '?')}  {entry.get('kind', '?'):<18} {fields}".rstrip()


def read_current(directory: Path, keep_following: bool,
                 stats: ReadStats | None = None) -> Iterator[dict[str, object]]:
    """Records of the current file; with ``keep_following``, then new ones, across rotations.

    Lines are read bounded (:data:`MAX_LINE_BYTES`), and only from a regular file: a FIFO or a
    device at the journal's path is named in ``stats``, never read.
    """
    path = directory / JOURNAL_FILE
    handle = None
    inode = None
    try:
        while True:
            if handle is None:
                try:
                    handle = open_regular(path)
                except FileNotFoundError:
                    handle = None
                else:
                    if handle is None:
                        if stats is not None:
                            stats.refused_files.append(f"{path}: not a regular file (a FIFO or a device?)")
                        return
                    inode = os.fstat(handle.fileno()).st_ino
                if handle is None:
                    if not keep_following:
                        return
                    time.sleep(0.2)
                    continue
            line = handle.readline(MAX_LINE_BYTES + 1)
            if line.endswith(b"\n") or len(line) > MAX_LINE_BYTES:
                if len(line) > MAX_LINE_BYTES and not line.endswith(b"\n"):
                    _skip_rest_of_line(handle)
                yield from parse_lines([line], stats)
                continue
            if not keep_following:
                yield from parse_lines([line], stats)
                return
            if line:  # a partial line: read it again once it is complete
                handle.seek(handle.tell() - len(line))
            time.sleep(0.2)
            try:
                rotated = path.stat().st_ino != inode
            except FileNotFoundError:
                rotated = True
            if rotated:  # finish the old file, the ones rotated after it, then the new one
                for rest in bounded_lines(handle, MAX_LINE_BYTES):
                    if rest is None and stats is not None:  # longer than any record
                        stats.corrupt += 1
                    yield from parse_lines([rest] if rest is not None else [], stats)
                handle.close()
                handle = None
                yield from _rotated_after(directory, inode, stats)
    finally:
        if handle is not None:
            handle.close()


def _skip_rest_of_line(handle: IO[bytes]) -> None:
    chunk = b"x"
    while chunk and not chunk.endswith(b"\n"):
        chunk = handle.readline(MAX_LINE_BYTES + 1)


def _rotated_after(
    directory: Path, inode: int | None, stats: ReadStats | None
) -> Iterator[dict[str, object]]:
    # several rotations between two polls: the files between the old one and the current one
    files = [p for p in journal_files(directory) if p.name != JOURNAL_FILE]
    inodes: list[int | None] = []
    for path in files:
        try:
            inodes.append(path.stat().st_ino)
        except FileNotFoundError:
            inodes.append(None)
    if inode not in inodes:
        return
    for path in files[inodes.index(inode) + 1 :]:
        try:
            yield from records_of(path, stats)
        except FileNotFoundError:
            continue


def run(args: argparse.Namespace) -> int:
    directory: Path
    if args.dir is not None:
        directory = args.dir
    else:
        cfg = daemon_config(args)
        if cfg is None:
            return 2
        directory = journal_dir(cfg.journal)
    try:
        since = parse_since(args.since, time.time()) if args.since else None
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    kinds = frozenset(args.kind) if args.kind else None
    if not directory.is_dir():
        print(f"journal: no journal directory {directory}", file=sys.stderr)
        return 1

    shown = read = 0

    def emit(entry: dict[str, object]) -> None:
        nonlocal shown, read
        read += 1
        if matches(entry, since, kinds):
            shown += 1
            print(json.dumps(entry) if args.json else format_record(entry), flush=args.follow)

    stats = ReadStats()
    try:
        for path in journal_files(directory):
            if path.name != JOURNAL_FILE:
                for entry in records_of(path, stats):
                    emit(entry)
        for entry in read_current(directory, args.follow, stats):
            emit(entry)
    except BrokenPipeError:
        raise  # the reader went away (`journal | head`): main() ends quietly
    except OSError as exc:
        print(f"journal: cannot read {directory}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    finally:
        if stats.summary() is not None:  # counted, never fatal
            print(f"journal: {stats.summary()}", file=sys.stderr)
    if not shown:  # on stderr: stdout stays the records (none), for pipes and --json
        wanted = [f"--kind {' '.join(sorted(kinds))}" if kinds else "",
                  f"--since {args.since}" if since else ""]  # fmt: skip
        filters = ", ".join(w for w in wanted if w)
        print(f"journal: nothing matched ({read} records in {directory}{'; ' + filters if filters else ''})",
              file=sys.stderr)  # fmt: skip
    return 0
