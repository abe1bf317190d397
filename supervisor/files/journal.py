"""The event journal's format and its readers (the writer is :mod:`supervisor.daemon.journal`).

One record a line, JSON::

    {"ts": "2026-12-12T06:40:01.123Z", "seq": 17, "t": 12.345, "kind": "transition", "from": "idle", ...}

``journal.jsonl`` is the current file, ``journal.jsonl.1`` the newest rotated, up to ``.N``. The
readers take what they find: a torn or foreign line (a power cut, a hand edit) is skipped. Used by
``gesture-supervisor journal`` and by the daemon at start (the previous run's last state).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path

JOURNAL_FILE = "journal.jsonl"
# every kind of record the daemon writes, and what it is (``journal --help`` lists them)
RECORD_KINDS: dict[str, str] = {
    "start": "the daemon started (config, source, state and cause, the previous run's last state)",
    "ready": "bus, models and source open, both drives healthy (READY=1)",
    "stop": "the daemon stopped (reason, state, exit code)",
    "drive_config": "a drive's boot configuration by SDO (configured: dead-man, objects; or refused: why)",
    "transition": "the state machine moved (from, to, cause)",
    "command": "the motion command changed (action, direction, twist, speed scale)",
    "fault": "a stop cause became active (cause, severity)",
    "fault_cleared": "a stop cause went away",
    "latch_cleared": "a latched cause was cleared",
    "reset": "the core judged a reset (source, accepted, cleared or reason)",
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


def parse_lines(lines: Iterable[str]) -> Iterator[dict[str, object]]:
    """Records from journal lines; a torn or foreign line (e.g. after a power cut) is skipped."""
    for line in lines:
        try:
            entry = json.loads(line)
        except ValueError:
            continue
        if isinstance(entry, dict) and "kind" in entry:
            yield entry


def read_journal(directory: Path) -> Iterator[dict[str, object]]:
    """Every record in ``directory``, oldest first.

    Raises:
        OSError: a journal file exists but cannot be read.
    """
    for path in journal_files(directory):
        with open(path, encoding="utf-8", errors="replace") as handle:
            yield from parse_lines(handle)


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


def last_recorded_state(directory: Path) -> dict[str, object] | None:
    """The newest record that names a state (a transition's ``to``, or a clean stop's ``state``).

    Returns ``None`` when there is no journal or it holds no state. Unreadable files count as empty.
    """
    for path in reversed(journal_files(directory)):
        last: dict[str, object] | None = None
        try:
            with open(path, encoding="utf-8", errors="replace") as handle:
                for entry in parse_lines(handle):
                    if entry.get("kind") == "transition" and "to" in entry:
                        last = {"state": entry["to"], "cause": entry.get("cause"), "ts": entry.get("ts")}
                    elif entry.get("kind") == "stop" and "state" in entry:
                        last = {"state": entry["state"], "cause": entry.get("cause"), "ts": entry.get("ts")}
        except OSError:
            continue
        if last is not None:
            return last
    return None
