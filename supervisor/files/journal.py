"""The event journal's format and its readers (the writer is :mod:`supervisor.daemon.journal`).

One record a line, JSON::

    {"ts": "2026-12-12T06:40:01.123Z", "seq": 17, "t": 12.345, "kind": "transition", "from": "idle", ...}

``journal.jsonl`` is the current file, ``journal.jsonl.1`` the newest rotated, up to ``.N``. The
readers take what they find: a torn or foreign line (a power cut, a hand edit) is skipped. Used by
``gesture-supervisor journal`` and by the daemon at start (the previous run's last state).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from supervisor.files.json_lines import bounded_lines, loads_object, open_regular

JOURNAL_FILE = "journal.jsonl"
# every kind of record the daemon writes, and what it is (``journal --help`` lists them)
RECORD_KINDS: dict[str, str] = {
    "start": "the daemon started (config, source, state and cause, the previous run's last state)",
    "ready": "bus, models and source open, both drives healthy (READY=1)",
    "stop": "the daemon stopped (reason, state, exit code)",
    "drive_config": "a drive's boot configuration by SDO (configured: dead-man, objects; or refused: why)",
    "drive_boot": "a drive's boot phase changed (side, node, phase, text, configurations, cause)",
    "transition": "the state machine moved (from, to, cause)",
    "command": "the motion command changed (action, direction, twist, speed scale)",
    "fault": "a stop cause became active (cause, severity)",
    "fault_cleared": "a stop cause went away",
    "latch_cleared": "a latched cause was cleared",
    "reset": "the core judged a reset (source, accepted, cleared or reason)",
    "gesture_ignored": "a motion gesture held since before idle: lower the hand first (gesture, reason)",
    "reset_request": "an operator reset over the socket (user, uid, result)",
    "reload": "a config reload (outcome, changed keys, errors)",
    "journal_recovered": "the journal could be written again (records lost meanwhile)",
}


def format_ts(epoch_s: float) -> str:
    """ISO 8601 UTC with milliseconds, e.g. ``2026-12-12T06:40:01.123Z``."""
    return datetime.fromtimestamp(epoch_s, UTC).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def parse_ts(text: str) -> float:
    """Inverse of :func:`format_ts`; also accepts any ISO 8601 form (naive means UTC).

    Raises:
        ValueError: ``text`` is not an ISO 8601 time.
    """
    stamp = datetime.fromisoformat(text.replace("Z", "+00:00"))
    if stamp.tzinfo is None:
        stamp = stamp.replace(tzinfo=UTC)
    return stamp.timestamp()


def journal_files(directory: Path) -> list[Path]:
    """Journal files in ``directory``, oldest first (``.N`` … ``.1``, then the current file)."""
    rotated = []
    for path in directory.glob(f"{JOURNAL_FILE}.*"):
        suffix = path.name.rsplit(".", 1)[1]
        if suffix.isdigit():
            rotated.append((int(suffix), path))
    files = [path for _, path in sorted(rotated, reverse=True)]
    current = directory / JOURNAL_FILE
    if current.exists():
        files.append(current)
    return files


# A record is a flat object of a few hundred bytes; anything far beyond is not one of ours. A
# line of 100 000 '[' once raised RecursionError at every start of `run`, a list as `kind` a
# TypeError in `journal`, /dev/zero as the journal a MemoryError, a FIFO a hang.
MAX_LINE_BYTES = 64 * 1024
MAX_RECORD_DEPTH = 16


@dataclass(slots=True)
class ReadStats:
    """What a read skipped: never fatal, always counted (``journal`` and ``run`` report it)."""

    corrupt: int = 0  # lines that are not a record: torn, too long, too deep, wrong types
    refused_files: list[str] = field(default_factory=list)  # "PATH: why" (a FIFO, a device)

    def summary(self) -> str | None:
        parts = [f"{self.corrupt} corrupt line(s) skipped"] if self.corrupt else []
        parts += [f"{why}, not read" for why in self.refused_files]
        return "; ".join(parts) or None


def parse_line(line: bytes | str, stats: ReadStats | None = None) -> dict[str, object] | None:
    """One journal line as a record, or None (counted in ``stats``) when it is not one."""
    data = line.encode("utf-8", "replace") if isinstance(line, str) else line
    if not data.strip():
        return None
    entry = loads_object(data, MAX_RECORD_DEPTH) if len(data) <= MAX_LINE_BYTES else None
    if entry is None or not isinstance(entry.get("kind"), str):
        if stats is not None:
            stats.corrupt += 1
        return None
    return entry


def parse_lines(lines: Iterable[bytes | str], stats: ReadStats | None = None) -> Iterator[dict[str, object]]:
    """Records from journal lines; a torn, foreign or hostile line is skipped (and counted)."""
    for line in lines:
        entry = parse_line(line, stats)
        if entry is not None:
            yield entry


def records_of(path: Path, stats: ReadStats | None = None) -> Iterator[dict[str, object]]:
    """The records of one journal file, read in bounded lines; a file that is not a regular file
    (a FIFO, ``/dev/zero``) is not read but named in ``stats``.

    Raises:
        OSError: the file exists but cannot be opened; FileNotFoundError when it is gone.
    """
    handle = open_regular(path)
    if handle is None:
        if stats is not None:
            stats.refused_files.append(f"{path}: not a regular file (a FIFO or a device?)")
        return
    with handle:
        for line in bounded_lines(handle, MAX_LINE_BYTES):
            if line is None:  # longer than any record
                if stats is not None:
                    stats.corrupt += 1
                continue
            entry = parse_line(line, stats)
            if entry is not None:
                yield entry


def read_journal(directory: Path, stats: ReadStats | None = None) -> Iterator[dict[str, object]]:
    """Every record in ``directory``, oldest first.

    Raises:
        OSError: a journal file exists but cannot be read.
    """
    for path in journal_files(directory):
        yield from records_of(path, stats)


def matches(entry: dict[str, object], since: float | None, kinds: frozenset[str] | None) -> bool:
    """Whether a record passes the ``--since`` / ``--kind`` filters."""
    if kinds is not None and entry.get("kind") not in kinds:
        return False
    if since is not None:
        try:
            return parse_ts(str(entry.get("ts", ""))) >= since
        except ValueError:
            return False
    return True


def last_recorded_state(directory: Path, stats: ReadStats | None = None) -> dict[str, object] | None:
    """The newest record that names a state (a transition's ``to``, or a clean stop's ``state``).

    Returns ``None`` when there is no journal or it holds no state. Never raises: an unreadable
    file counts as empty, a corrupt line is skipped (both counted in ``stats``).
    """
    try:
        files = list(reversed(journal_files(directory)))
    except OSError:
        return None
    for path in files:
        last: dict[str, object] | None = None
        try:
            for entry in records_of(path, stats):
                if entry.get("kind") == "transition" and "to" in entry:
                    last = {"state": entry["to"], "cause": entry.get("cause"), "ts": entry.get("ts")}
                elif entry.get("kind") == "stop" and "state" in entry:
                    last = {"state": entry["state"], "cause": entry.get("cause"), "ts": entry.get("ts")}
        except OSError:
            continue
        if last is not None:
            return last
    return None
