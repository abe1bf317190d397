"""The journal reader tolerates anything (issue 24, #2): a corrupt line is skipped and counted,
never fatal to ``run`` or ``journal``; FIFOs and devices are named, never read.

Before: a line of 100 000 ``[`` raised ``RecursionError`` in ``last_recorded_state`` (``run``
exited 1 with a traceback at every start), ``journal`` crashed on the same line, raised
``TypeError`` on a ``kind`` that is a list or dict, ``MemoryError`` on ``/dev/zero`` and hung on
a FIFO.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from harness import Daemon, cli

from supervisor.files.journal import MAX_LINE_BYTES, ReadStats, last_recorded_state, read_journal

GOOD = {"ts": "2026-01-01T00:00:00.000Z", "kind": "transition", "from": "confirming", "to": "executing",
        "cause": "hold_elapsed"}  # fmt: skip
HOSTILE = [
    "[" * 100_000,  # RecursionError in json.loads
    '{"kind": ["fault"], "ts": "x"}',  # TypeError: unhashable / format spec
    '{"kind": {"a": 1}}',
    '{"kind": 7}',
    '{"no_kind": 1}',
    "[1, 2, 3]",
    '{"kind": "fault", "x": ' + "[" * 40 + "]" * 40 + "}",  # deeper than any record
    '{"kind": "fault", "pad": "' + "x" * (MAX_LINE_BYTES + 10) + '"}',  # longer than any record
    "\x00\xff garbage",
    '{"kind": "fault", "torn": tr',  # a power cut mid-line
]


def _journal(tmp_path: Path) -> Path:
    directory = tmp_path / "journal"
    directory.mkdir()
    lines = [json.dumps(GOOD), *HOSTILE, json.dumps({**GOOD, "to": "idle", "cause": "reset"})]
    text = "\n".join(lines) + "\n"
    (directory / "journal.jsonl").write_text(text, encoding="utf-8", errors="surrogateescape")
    return directory


def test_last_recorded_state_skips_and_counts_every_corrupt_line(tmp_path: Path) -> None:
    stats = ReadStats()
    state = last_recorded_state(_journal(tmp_path), stats)
    assert state == {"state": "idle", "cause": "reset", "ts": GOOD["ts"]}
    assert stats.corrupt == len(HOSTILE)
    assert [r["kind"] for r in read_journal(tmp_path / "journal")] == ["transition", "transition"]


def test_journal_prints_the_good_records_and_counts_the_rest(tmp_path: Path) -> None:
    directory = _journal(tmp_path)
    for extra in ([], ["--json"], ["--kind", "transition"], ["--since", "3650d"]):
        proc = cli("journal", "--dir", str(directory), *extra)
        assert proc.returncode == 0, proc.stderr
        assert "Traceback" not in proc.stderr
        assert proc.stdout.count("transition") == 2
        assert f"journal: {len(HOSTILE)} corrupt line(s) skipped" in proc.stderr


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_a_fifo_or_a_device_as_the_journal_is_named_not_read(tmp_path: Path, kind: str) -> None:
    directory = tmp_path / "journal"
    directory.mkdir()
    current = directory / "journal.jsonl"
    if kind == "fifo":
        os.mkfifo(current)  # opening it to read once waited for a writer forever
    else:
        current.symlink_to("/dev/zero")  # reading it once ran out of memory
    (directory / "journal.jsonl.1").write_text(json.dumps(GOOD) + "\n")
    proc = cli("journal", "--dir", str(directory))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("transition") == 1  # the rotated file is still read
    assert "journal.jsonl: not a regular file (a FIFO or a device?), not read" in proc.stderr
    stats = ReadStats()
    assert last_recorded_state(directory, stats)["state"] == "executing"  # type: ignore[index]
    assert len(stats.refused_files) == 1


def test_run_starts_on_a_corrupt_journal_and_says_what_it_skipped(tmp_path: Path) -> None:
    journal = tmp_path / "journal"
    journal.mkdir(parents=True)
    (journal / "journal.jsonl").write_text(json.dumps(GOOD) + "\n" + "[" * 100_000 + "\n")
    daemon = Daemon(tmp_path)
    try:
        daemon.start()
        status = daemon.status()
    finally:
        daemon.stop()
    assert status["state"] == "estop"  # boots latched, as always
    log = daemon.log_text()
    assert "Traceback" not in log and "RecursionError" not in log
    assert "last recorded state: executing (hold_elapsed)" in log
    assert "1 corrupt line(s) skipped" in log
