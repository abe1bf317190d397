"""``gesture-supervisor journal``: filters, human and JSON output, ``--follow`` across rotations."""

from __future__ import annotations

import json
import queue
import subprocess
import threading
from pathlib import Path

from harness import CLI, REPO, cli

from supervisor.cli.journal import parse_since
from supervisor.config.daemon import JournalConfig
from supervisor.daemon.journal import EventJournal


def _journal(directory: Path, **overrides: object) -> EventJournal:
    journal = EventJournal(
        JournalConfig.model_validate({"dir": str(directory), "flush_interval_s": 0.0, **overrides})
    )
    journal.start()
    return journal


def test_kind_filter_and_both_output_formats(tmp_path: Path) -> None:
    journal = _journal(tmp_path)
    journal.record("transition", t=1.0, **{"from": "estop", "to": "idle", "cause": "reset"})
    journal.record("fault", t=2.0, cause="bus_error", severity="estop")
    journal.close()

    text = cli("journal", "--dir", str(tmp_path), "--kind", "fault")
    as_json = cli("journal", "--dir", str(tmp_path), "--json", "--kind", "transition", "--kind", "fault")

    assert text.returncode == 0 and len(text.stdout.splitlines()) == 1
    assert "fault" in text.stdout and "cause=bus_error severity=estop" in text.stdout
    assert [json.loads(x)["kind"] for x in as_json.stdout.splitlines()] == ["transition", "fault"]


def test_since_accepts_ages_and_iso_times_and_rejects_garbage(tmp_path: Path) -> None:
    journal = _journal(tmp_path)
    journal.record("start")
    journal.close()

    recent = cli("journal", "--dir", str(tmp_path), "--since", "10m")
    future = cli("journal", "--dir", str(tmp_path), "--since", "2999-01-01T00:00")
    bad = cli("journal", "--dir", str(tmp_path), "--since", "yesterday")

    assert recent.returncode == 0 and "start" in recent.stdout
    assert future.returncode == 0 and future.stdout == ""
    assert bad.returncode == 2 and "neither an age" in bad.stderr and "Traceback" not in bad.stderr
    assert parse_since("90s", 1000.0) == 910.0 and parse_since("2h", 10_000.0) == 2800.0


def test_follow_prints_new_records_across_a_rotation(tmp_path: Path) -> None:
    journal = _journal(tmp_path, max_bytes=4096)
    journal.record("start")
    follower = subprocess.Popen(
        [*CLI, "journal", "--dir", str(tmp_path), "--follow", "--json",
         "--kind", "command", "--kind", "start"],
        stdout=subprocess.PIPE, text=True, cwd=REPO,
    )  # fmt: skip
    lines: queue.Queue[str] = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(x) for x in follower.stdout], daemon=True)  # type: ignore[union-attr]
    reader.start()
    try:
        first = json.loads(lines.get(timeout=30))  # the follower is reading the file now
        for index in range(120):  # ~8 KiB: at least one rotation while it follows
            journal.record("command", index=index)
        journal.close()
        seen = [json.loads(lines.get(timeout=20)) for _ in range(120)]
    finally:
        follower.kill()
        follower.wait(5)

    assert first["kind"] == "start"
    assert [r["index"] for r in seen] == list(range(120))
    assert (tmp_path / "journal.jsonl.1").exists()


def test_missing_directory_is_a_clear_error(tmp_path: Path) -> None:
    done = cli("journal", "--dir", str(tmp_path / "nope"))

    assert done.returncode == 1 and "no journal directory" in done.stderr


def test_nothing_matched_is_said_on_stderr_with_the_filters(tmp_path: Path) -> None:
    journal = _journal(tmp_path)
    journal.record("start")
    journal.record("fault", t=2.0, cause="bus_error", severity="estop")
    journal.close()

    none = cli("journal", "--dir", str(tmp_path), "--kind", "transition")
    some = cli("journal", "--dir", str(tmp_path), "--kind", "fault")

    assert none.returncode == 0 and none.stdout == ""  # stdout stays the records: none
    assert f"journal: nothing matched (2 records in {tmp_path}; --kind transition)" in none.stderr
    assert some.returncode == 0 and "nothing matched" not in some.stderr
